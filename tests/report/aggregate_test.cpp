// Aggregate statistics (report/aggregate.hpp; Agarwal et al. 2021): the interquartile mean,
// percentiles, the probability of improvement and the stratified bootstrap, against values
// worked out by hand on small inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "core/error.hpp"
#include "report/aggregate.hpp"
#include "report/aggregate_table.hpp"

namespace cdacn::report {
namespace {

TEST(InterquartileMean, CutsAQuarterOfTheRunsFromEachEnd) {
  EXPECT_DOUBLE_EQ(interquartile_mean(std::vector<double>{4, 1, 3, 2}), 2.5);  // mean(2, 3)
  EXPECT_DOUBLE_EQ(interquartile_mean(std::vector<double>{1, 2, 3, 4, 5, 6, 7, 8}), 4.5);
  // n = 6 cuts 1 from each end (floor(6/4)): mean(2, 3, 4, 5), the outlier 100 gone.
  EXPECT_DOUBLE_EQ(interquartile_mean(std::vector<double>{5, 1, 100, 2, 3, 4}), 3.5);
  EXPECT_DOUBLE_EQ(interquartile_mean(std::vector<double>{1, 2, 3, 4, 100}), 3.0);
  EXPECT_DOUBLE_EQ(interquartile_mean(std::vector<double>{1, 2, 9}), 4.0);  // n < 4: the mean
  EXPECT_DOUBLE_EQ(interquartile_mean(std::vector<double>{-7}), -7.0);
  EXPECT_THROW(interquartile_mean(std::vector<double>{}), Error);
  EXPECT_THROW(interquartile_mean(std::vector<double>{1, std::nan("")}), Error);
}

TEST(Percentile, LinearBetweenOrderStatisticsAsNumpy) {
  const std::vector<double> x{4, 1, 3, 2};
  EXPECT_DOUBLE_EQ(percentile(x, 0), 1.0);
  EXPECT_DOUBLE_EQ(percentile(x, 100), 4.0);
  EXPECT_DOUBLE_EQ(percentile(x, 50), 2.5);     // position 1.5
  EXPECT_DOUBLE_EQ(percentile(x, 2.5), 1.075);  // position 0.075
  EXPECT_DOUBLE_EQ(percentile(x, 97.5), 3.925);
  EXPECT_DOUBLE_EQ(percentile({5}, 97.5), 5.0);
  EXPECT_THROW(percentile({}, 50), Error);
  EXPECT_THROW(percentile(x, 101), Error);
  EXPECT_THROW(percentile(x, std::nan("")), Error);
}

TEST(ProbabilityOfImprovement, PairsWithTiesCountingHalf) {
  // (1,1) tie 0.5, (1,0) 1, (2,1) 1, (2,0) 1: 3.5 of 4 pairs.
  EXPECT_DOUBLE_EQ(probability_of_improvement(std::vector<double>{1, 2}, std::vector<double>{1, 0}),
                   0.875);
  EXPECT_DOUBLE_EQ(probability_of_improvement(std::vector<double>{1, 2}, std::vector<double>{1, 2}),
                   0.5);
  EXPECT_DOUBLE_EQ(probability_of_improvement(std::vector<double>{0}, std::vector<double>{3, 4}),
                   0.0);
  // P(X > Y) + P(Y > X) = 1 for any two samples.
  const std::vector<double> a{0.3, -1, 2, 2, 5}, b{2, 0.1, 7};
  EXPECT_DOUBLE_EQ(probability_of_improvement(a, b) + probability_of_improvement(b, a), 1.0);
  EXPECT_THROW(probability_of_improvement(std::vector<double>{}, a), Error);
}

TEST(StratifiedBootstrap, ResamplesWithinEachEnvironment) {
  // Environment A's runs are all 0, B's all 1: every stratified resample is {0, 0, 1, 1},
  // whose IQM is mean(0, 1) = 0.5, so the interval is the point. (Resampling the four runs
  // together would give IQMs from 0 to 1.)
  const Interval strat = iqm_interval({{0, 0}, {1, 1}}, 7);
  EXPECT_DOUBLE_EQ(strat.point, 0.5);
  EXPECT_DOUBLE_EQ(strat.lower, 0.5);
  EXPECT_DOUBLE_EQ(strat.upper, 0.5);
  // One environment with runs 0 and 1: a resample's IQM (n = 2: the mean) is 0, 0.5 or 1 with
  // probabilities 1/4, 1/2, 1/4, so the 2.5% and 97.5% percentiles of 2000 draws are 0 and 1.
  const Interval two = iqm_interval({{0, 1}}, 7);
  EXPECT_DOUBLE_EQ(two.point, 0.5);
  EXPECT_DOUBLE_EQ(two.lower, 0.0);
  EXPECT_DOUBLE_EQ(two.upper, 1.0);
  EXPECT_THROW(iqm_interval({}, 1), Error);
  EXPECT_THROW(iqm_interval({{1}, {}}, 1), Error);
  EXPECT_THROW(iqm_interval({{1, 2}}, 1, 0), Error);
}

TEST(StratifiedBootstrap, SeededAndInsideTheScores) {
  const TaskScores scores{{0.1, 0.4, 0.35, 0.8, 0.2}, {1.5, 1.1, 0.9}};
  const Interval a = iqm_interval(scores, 42), b = iqm_interval(scores, 42);
  EXPECT_EQ(a.lower, b.lower);
  EXPECT_EQ(a.upper, b.upper);
  const Interval c = iqm_interval(scores, 43);
  EXPECT_TRUE(c.lower != a.lower || c.upper != a.upper);
  EXPECT_LE(a.lower, a.point);
  EXPECT_GE(a.upper, a.point);
  EXPECT_GE(a.lower, 0.1);
  EXPECT_LE(a.upper, 1.5);
  EXPECT_LT(a.lower, a.upper);
}

TEST(ImprovementInterval, AveragedOverEnvironmentsWithItsBootstrap) {
  // x beats y in every pair of every environment: P = 1 in every resample.
  const Interval sure = improvement_interval({{1, 1}, {5}}, {{0, 0}, {4, 3}}, 3);
  EXPECT_DOUBLE_EQ(sure.point, 1.0);
  EXPECT_DOUBLE_EQ(sure.lower, 1.0);
  EXPECT_DOUBLE_EQ(sure.upper, 1.0);
  // x = {1, 0} against y = {0.5, 0.5}: P = 2/4; resampling x gives {1,1} (P 1), {1,0} or
  // {0,1} (P 0.5), {0,0} (P 0), so the interval is [0, 1].
  const Interval even = improvement_interval({{1, 0}}, {{0.5, 0.5}}, 3);
  EXPECT_DOUBLE_EQ(even.point, 0.5);
  EXPECT_DOUBLE_EQ(even.lower, 0.0);
  EXPECT_DOUBLE_EQ(even.upper, 1.0);
  // Two environments: P is the mean of theirs, (1 + 0) / 2.
  EXPECT_DOUBLE_EQ(improvement_interval({{2}, {0}}, {{1}, {1}}, 3).point, 0.5);
  EXPECT_THROW(improvement_interval({{1}}, {{1}, {2}}, 3), Error);
  EXPECT_THROW(improvement_interval({}, {}, 3), Error);
}

TEST(MinMaxNormalized, LowestAndHighestOfAllAlgorithmsOnTheEnvironment) {
  const auto n = min_max_normalized({{1, 3}, {5}});
  EXPECT_EQ(n, (std::vector<std::vector<double>>{{0, 0.5}, {1}}));
  EXPECT_EQ(min_max_normalized({{2, 2}, {2}}), (std::vector<std::vector<double>>{{0, 0}, {0}}));
  EXPECT_THROW(min_max_normalized({{1, std::numeric_limits<double>::infinity()}}), Error);
}

VariantSummary summary(const std::string& group, const std::string& name,
                       std::vector<double> finals) {
  VariantSummary v;
  v.group = group;
  v.name = name;
  v.variant = agent::Variant::try_parse(name);
  for (const double f : finals) {
    v.per_seed.emplace_back();
    v.per_seed.back().final_score = f;
  }
  return v;
}

// results.md's section on a tiny grid, every number worked out by hand (aggregate.hpp's rules).
TEST(AggregateMarkdown, IqmAndImprovementOnATinyGrid) {
  const std::vector<VariantSummary> s{
      summary("g1", "C-DACN-S", {0.1, 0.3}), summary("g1", "DACN-S", {0.0, 0.2}),
      summary("g1", "DDPG", {9, 9}),  // a reference: not in the section
      summary("g2", "C-DACN-S", {1.0}), summary("g2", "DACN-S", {2.0})};
  const std::string md = aggregate_markdown(s);
  // g1: the mean of two seeds; a resample's mean is 0.1, 0.2 or 0.3 (1/4, 1/2, 1/4).
  // all groups: g1 normalised by [0, 0.3], g2 by [1, 2]: C-DACN-S {1/3, 1} and {0}, IQM (n = 3,
  // no cut) 4/9; resamples give 2/9, 4/9, 6/9. DACN-S {0, 2/3} and {1}: 5/9, in [3/9, 7/9].
  EXPECT_NE(md.find("| variant | g1 | g2 | all groups (normalised) |\n|---|---:|---:|---:|\n"
                    "| C-DACN-S | 0.2000 [0.1000, 0.3000] (2) | 1.0000 [1.0000, 1.0000] (1) | "
                    "0.444 [0.222, 0.667] |\n"
                    "| DACN-S | 0.1000 [0.0000, 0.2000] (2) | 2.0000 [2.0000, 2.0000] (1) | "
                    "0.556 [0.333, 0.778] |\n"),
            std::string::npos)
      << md;
  // P(C-DACN-S > DACN-S): g1 3 of 4 pairs; resamples reach 0 (x {.1,.1}, y {.2,.2}: 1/16) and
  // 1 (x {.3,.3}: 1/4). g2: 1 < 2 always. All groups: (0.75 + 0) / 2, in [0, 0.5].
  EXPECT_NE(md.find("| rule | g1 | g2 | all groups |\n|---|---:|---:|---:|\n"
                    "| S (C-DACN-S > DACN-S) | 0.75 [0.00, 1.00] | 0.00 [0.00, 0.00] | "
                    "0.38 [0.00, 0.50] |\n"),
            std::string::npos)
      << md;
  // C-DACN-S - DACN-S. g1: 0.1, a = b = 0.02 / 2, df 2, half-width 4.302653 * sqrt(0.02) =
  // 0.608488; the seeds: t(0.975, 2 (n - 1)) / sqrt(n) < 0.5 first at n = 17 (2.036933 / 4.1231
  // = 0.4940; n = 16: 2.042272 / 4 = 0.5106). g2: one seed a side, no interval.
  EXPECT_NE(md.find("| S | g1 | 2 + 2 | 0.1000 | [-0.5085, 0.7085] | no | 17 |\n"
                    "| S | g2 | 1 + 1 | -1.0000 | - | needs 2 or more seeds of each | - |\n"),
            std::string::npos)
      << md;
  // Separated (welch_difference's hand case), and two stuck actors scoring the same.
  const std::string md2 =
      aggregate_markdown({summary("g", "C-DACN-G", {1, 2, 3}), summary("g", "DACN-G", {4, 5, 6}),
                          summary("g", "C-DACN-TD", {1, 1}), summary("g", "DACN-TD", {1, 1})});
  EXPECT_NE(md2.find("| G | g | 3 + 3 | -3.0000 | [-5.2670, -0.7330] | yes: DACN higher | - |\n"),
            std::string::npos)
      << md2;
  EXPECT_NE(md2.find("| TD | g | 2 + 2 | 0.0000 | [0.0000, 0.0000] | no | never (equal means) |\n"),
            std::string::npos)
      << md2;
  EXPECT_EQ(md.find("DDPG"), std::string::npos);
  EXPECT_EQ(aggregate_markdown({summary("g", "DDPG", {1})}), "");
  EXPECT_EQ(aggregate_markdown(s), md);  // seeded
}

// A group where one thesis variant ran says nothing between variants once normalised (its worst
// seed 0, its best 1): it is left out of "all groups", and a variant that ran only in such
// groups shows '-' there. With no group of two variants there is no aggregate figure.
TEST(AggregateMarkdown, GroupsOfOneVariantLeftOutOfAllGroups) {
  const std::vector<VariantSummary> s{
      summary("g1", "C-DACN-S", {0.1, 0.3}), summary("g1", "DACN-S", {0.0, 0.2}),
      summary("g2", "C-DACN-S", {1.0}), summary("g3", "C-DACN-H", {5.0, 7.0})};
  const std::string md = aggregate_markdown(s);
  // g1 alone, normalised by [0, 0.3]: C-DACN-S {1/3, 1}, mean 2/3, resamples 1/3 (1/4 of them),
  // 2/3 or 1 (1/4); DACN-S {0, 2/3}: 1/3 in [0, 2/3]. g2 and g3 (one variant each) are not in it.
  EXPECT_NE(md.find("| variant | g1 | g2 | g3 | all groups (normalised) |\n"
                    "|---|---:|---:|---:|---:|\n"
                    "| C-DACN-S | 0.2000 [0.1000, 0.3000] (2) | 1.0000 [1.0000, 1.0000] (1) | - | "
                    "0.667 [0.333, 1.000] |\n"
                    "| DACN-S | 0.1000 [0.0000, 0.2000] (2) | - | - | 0.333 [0.000, 0.667] |\n"
                    "| C-DACN-H | - | - | 6.0000 [5.0000, 7.0000] (2) | - |\n"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("groups holding one variant left out"), std::string::npos) << md;
  const AggregateFigure f = aggregate_figure(s);
  // The last field: seeds per group taking part (g2's one seed is not in it).
  EXPECT_NE(f.data.find("\nC-DACN-S 0.666667 0.333333 1.000000 2\n"), std::string::npos) << f.data;
  EXPECT_NE(f.data.find("\nDACN-S 0.333333 0.000000 0.666667 2\n"), std::string::npos) << f.data;
  EXPECT_EQ(f.data.find("C-DACN-H"), std::string::npos) << f.data;

  // The summed and the two-Adam update in two groups, one variant each (results/pendulum-quick):
  // no "all groups" figure at all, and the column is '-'.
  const std::vector<VariantSummary> apart{summary("summed", "C-DACN-G-summed", {-0.9, -0.8}),
                                          summary("two-adam", "C-DACN-G", {-2.0, -0.8})};
  const std::string md2 = aggregate_markdown(apart);
  EXPECT_NE(md2.find("| C-DACN-G-summed | -0.8500 [-0.9000, -0.8000] (2) | - | - |\n"),
            std::string::npos)
      << md2;
  EXPECT_NE(md2.find("| C-DACN-G | - | -1.4000 [-2.0000, -0.8000] (2) | - |\n"), std::string::npos)
      << md2;
  EXPECT_TRUE(aggregate_figure(apart).data.empty());
  EXPECT_TRUE(aggregate_figure(apart).script.empty());
}

// The figure says how many runs each "all groups" interval rests on, per group ("3+1"), and how
// many seed pairs each P(C-DACN > DACN) does ("9+1"): a group with one seed adds no spread to the
// bootstrap, so a reader must see where an interval is narrower than its runs support.
TEST(AggregateFigure, LabelsEachIntervalWithItsRunsPerGroup) {
  const std::vector<VariantSummary> s{
      summary("acrobot", "C-DACN-S", {0.1, 0.2, 0.3}),
      summary("acrobot", "DACN-S", {0.0, 0.1, 0.4}), summary("bounce", "C-DACN-S", {1.0}),
      summary("bounce", "DACN-S", {0.0}), summary("bounce", "C-DACN-G", {0.5, 0.7})};
  const AggregateFigure f = aggregate_figure(s);
  const auto line_of = [&](const std::string& head, std::size_t from) {
    const std::size_t at = f.data.find("\n" + head + " ", from);
    EXPECT_NE(at, std::string::npos) << head << "\n" << f.data;
    if (at == std::string::npos) return std::string();
    return f.data.substr(at + 1, f.data.find('\n', at + 1) - at - 1);
  };
  const auto last_field = [](const std::string& l) { return l.substr(l.rfind(' ') + 1); };
  EXPECT_EQ(last_field(line_of("C-DACN-S", 0)), "3+1");
  EXPECT_EQ(last_field(line_of("DACN-S", 0)), "3+1");
  EXPECT_EQ(last_field(line_of("C-DACN-G", 0)), "2");
  // P(C-DACN-S > DACN-S): 3 x 3 pairs on acrobot, 1 x 1 on bounce; G has no separate side.
  const std::size_t block1 = f.data.find("# block 1");
  ASSERT_NE(block1, std::string::npos) << f.data;
  EXPECT_EQ(last_field(line_of("S", block1)), "9+1");
  EXPECT_EQ(f.data.find("\nG ", block1), std::string::npos) << f.data;
  // The script puts them in the tick labels and says what they mean.
  EXPECT_NE(f.script.find("ytic(strcol(1).' (seeds '.strcol(5).')')"), std::string::npos)
      << f.script;
  EXPECT_NE(f.script.find("ytic(strcol(1).' (pairs '.strcol(5).')')"), std::string::npos)
      << f.script;
  EXPECT_NE(f.script.find("adds no spread"), std::string::npos) << f.script;
}

// The same cells from pixels and from state: "<env>-pixels" minus "<env>-state" per variant in
// both, with the hand cases above; a group's '|' escaped; no pair of groups, no table.
TEST(AggregateMarkdown, PixelsMinusStateForTheSameCell) {
  const std::string md = aggregate_markdown(
      {summary("acrobot-pixels", "C-DACN-G", {1, 2, 3}),
       summary("acrobot-pixels", "DACN-S", {0.1, 0.3}),
       summary("acrobot-pixels", "C-DACN-H", {1, 2}),  // no state run: not in the table
       summary("acrobot-state", "C-DACN-G", {4, 5, 6}),
       summary("acrobot-state", "DACN-S", {0.0, 0.2}), summary("b|x-pixels", "C-DACN-S", {1}),
       summary("b|x-state", "C-DACN-S", {0.5})});
  const std::size_t at = md.find("\nPixels minus state per variant");
  ASSERT_NE(at, std::string::npos) << md;
  EXPECT_NE(
      md.find("| variant | environment | seeds (pixels + state) | pixels - state, final | 95% "
              "interval (Welch) | separated | seeds of each to separate at this spread |\n"
              "|---|---|---:|---:|---:|---|---:|\n"
              "| C-DACN-G | acrobot | 3 + 3 | -3.0000 | [-5.2670, -0.7330] | yes: state higher "
              "| - |\n"
              "| DACN-S | acrobot | 2 + 2 | 0.1000 | [-0.5085, 0.7085] | no | 17 |\n"
              "| C-DACN-S | b\\|x | 1 + 1 | 0.5000 | - | needs 2 or more seeds of each | - |\n",
              at),
      std::string::npos)
      << md;
  EXPECT_EQ(md.find("| C-DACN-H | acrobot |"), std::string::npos) << md;
  // The group names of the other tables are escaped too.
  EXPECT_NE(md.find("| b\\|x-pixels |"), std::string::npos) << md;
  EXPECT_EQ(aggregate_markdown({summary("acrobot-pixels", "C-DACN-G", {1, 2}),
                                summary("bounce-state", "C-DACN-G", {1, 2})})
                .find("Pixels minus state"),
            std::string::npos);
}

}  // namespace
}  // namespace cdacn::report
