// The report's choice of score and its extra columns (docs/report.md, "Which score, and the
// columns beyond final, best and AUC"): the metric read by name (eval_return beside the
// thesis's avg_reward), the mean of the last K evaluations and the first evaluation at a
// threshold, each by hand on a two-seed grid, the exact table text, the per-seed table, the
// figures' labels and data columns, and the bad inputs (unknown metric, k = 0, a NaN return).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "report/grid.hpp"
#include "report/metric.hpp"
#include "report/plot.hpp"
#include "report/stats.hpp"
#include "report/summary.hpp"
#include "report/table.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace cdacn::report;
using cdacn::Error;
using cdacn::testing::TempDir;

namespace {

void write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

std::string error_of(const auto& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

// Two seeds of C-DACN-G whose eval_return and avg_reward differ, so a test sees which one the
// report read. eval_return: seed0 -300 -250 -150 -100, seed1 -320 -180 -210 -190 at 0..30.
void return_grid(const fs::path& grid) {
  const std::string head = "iteration,avg_reward,avg_q,eval_return,epsilon\n";
  write(grid / "p/C-DACN-G/seed0/metrics.csv",
        head + "0,-1.5,0,-300,1\n10,-1.25,0,-250,1\n20,-0.75,0,-150,1\n30,-0.5,0,-100,1\n");
  write(grid / "p/C-DACN-G/seed1/metrics.csv",
        head + "0,-1.6,0,-320,1\n10,-0.9,0,-180,1\n20,-1.05,0,-210,1\n30,-0.95,0,-190,1\n");
}

const double kT1 = 12.706204736174704;  // t(0.975, 1 df)

}  // namespace

TEST(MeanOfLast, TheLastKScoresByHand) {
  const std::vector<double> r = {-4, 1, 2, 6};
  EXPECT_DOUBLE_EQ(mean_of_last(r, 1), 6);
  EXPECT_DOUBLE_EQ(mean_of_last(r, 2), 4);
  EXPECT_DOUBLE_EQ(mean_of_last(r, 3), 3);
  EXPECT_DOUBLE_EQ(mean_of_last(r, 4), 1.25);
  EXPECT_NE(error_of([&] { mean_of_last(r, 0); }).find("k must be >= 1"), std::string::npos);
  EXPECT_NE(error_of([&] { mean_of_last(r, 5); }).find("last 5 evaluations of a curve of 4"),
            std::string::npos);
}

TEST(FirstReaching, TheFirstIndexAtOrAboveTheThreshold) {
  const std::vector<double> r = {-3, -1, 2, -5, 2};
  EXPECT_EQ(first_reaching(r, -4), 0u);
  EXPECT_EQ(first_reaching(r, -1), 1u);  // equal counts as reached
  EXPECT_EQ(first_reaching(r, 0), 2u);
  EXPECT_EQ(first_reaching(r, 2.5), std::nullopt);
  EXPECT_EQ(first_reaching({}, 0), std::nullopt);
}

TEST(Metric, KnownByItsColumnAndAnUnknownNameIsAnError) {
  EXPECT_EQ(metric_named("avg_reward").name, "average reward per step");
  EXPECT_EQ(metric_named("eval_return").column, "eval_return");
  EXPECT_EQ(error_of([] { metric_named("return"); }),
            "unknown metric 'return' (choose avg_reward or eval_return)");
  EXPECT_EQ(error_of([] { metric_named("a\nb"); }),
            "unknown metric 'a\\nb' (choose avg_reward or eval_return)");
}

TEST(ReadMetrics, TheMetricsColumnIsTheScoreAndANanReturnIsAnErrorSayingWhy) {
  TempDir dir;
  return_grid(dir.path());
  const fs::path csv = dir.path() / "p/C-DACN-G/seed0/metrics.csv";
  EXPECT_EQ(read_metrics(csv).score, (std::vector<double>{-1.5, -1.25, -0.75, -0.5}));
  EXPECT_EQ(read_metrics(csv, nullptr, kEvalReturn).score,
            (std::vector<double>{-300, -250, -150, -100}));
  // No evaluation episode ended: eval_return is nan. Read by default it is ignored; as the
  // metric, an error that names the file, the line and what to do.
  write(csv, "iteration,avg_reward,avg_q,eval_return\n0,-0.1,0,nan\n10,-0.1,0,-20\n");
  EXPECT_EQ(read_metrics(csv).score, (std::vector<double>{-0.1, -0.1}));
  const std::string e = error_of([&] { read_metrics(csv, nullptr, kEvalReturn); });
  for (const char* part : {"line 2", "column 'eval_return'", "'nan' is not finite",
                           "no evaluation episode ended", "--metric avg_reward"})
    EXPECT_NE(e.find(part), std::string::npos) << e;
  write(csv, "iteration,avg_reward,avg_q\n0,-0.1,0\n");
  EXPECT_NE(error_of([&] {
              read_metrics(csv, nullptr, kEvalReturn);
            }).find("the header has no column 'eval_return'"),
            std::string::npos);
}

TEST(SummarizeVariant, TheLastKAndTheFirstEvaluationAtAThresholdByHand) {
  TempDir dir;
  return_grid(dir.path());
  std::vector<std::string> notes;
  const Grid grid = scan_grid(dir.path(), {}, kEvalReturn);
  const VariantSummary s = summarize_variant(grid.variants.at(0), notes, {2, -200.0});
  EXPECT_TRUE(notes.empty());
  ASSERT_EQ(s.per_seed.size(), 2u);
  // Last 2: seed0 (-150 - 100) / 2 = -125, seed1 (-210 - 190) / 2 = -200; mean -162.5,
  // sd 75 / sqrt(2), CI t1 sd / sqrt(2) = t1 * 37.5.
  EXPECT_DOUBLE_EQ(*s.per_seed[0].last_mean, -125);
  EXPECT_DOUBLE_EQ(*s.per_seed[1].last_mean, -200);
  ASSERT_TRUE(s.last_mean);
  EXPECT_DOUBLE_EQ(s.last_mean->mean, -162.5);
  EXPECT_NEAR(*s.last_mean->ci, kT1 * 37.5, 1e-9);
  // First >= -200: seed0 at 20 (-150), seed1 at 10 (-180).
  EXPECT_EQ(s.per_seed[0].first_reaching, 20);
  EXPECT_EQ(s.per_seed[1].first_reaching, 10);
  // Final, best and AUC (without the untrained row) of the returns, each seed's own.
  EXPECT_DOUBLE_EQ(s.per_seed[0].final_score, -100);
  EXPECT_DOUBLE_EQ(s.per_seed[1].best, -180);
  EXPECT_DOUBLE_EQ(s.per_seed[0].auc, -500.0 / 3);
  EXPECT_DOUBLE_EQ(s.final_score.mean, -145);
  // The untrained row counts for the threshold (a level the untrained policy already has is
  // reached at 0); a level nobody reaches is never; no option, no column.
  EXPECT_EQ(summarize_variant(grid.variants[0], notes, {{}, -350.0}).per_seed[1].first_reaching, 0);
  const VariantSummary never = summarize_variant(grid.variants[0], notes, {{}, -90.0});
  EXPECT_EQ(never.per_seed[0].first_reaching, std::nullopt);
  EXPECT_FALSE(never.last_mean);
  EXPECT_FALSE(never.per_seed[0].last_mean);
  // More evaluations asked for than the seeds share: a note, and no mean of the last K.
  const VariantSummary short_curve = summarize_variant(grid.variants[0], notes, {5, {}});
  EXPECT_FALSE(short_curve.last_mean);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_EQ(notes[0],
            "p/C-DACN-G: 4 evaluations in common, fewer than the last 5 asked for; no mean of "
            "the last 5");
}

TEST(Table, TheChosenMetricsColumnsAndTheTableOfSeedsAsText) {
  TempDir dir;
  return_grid(dir.path());
  std::vector<std::string> notes;
  TableOptions o{kEvalReturn, {2, -200.0}, true};
  const auto summaries = summarize_grid(scan_grid(dir.path(), {}, o.metric), notes, o.summary);
  // Final -100 and -190: -145 +- t1 * 45; best -100, -180: -140 +- t1 * 40; AUC -166.6667 and
  // -193.3333: -180 +- t1 * 13.3333; last 2: -162.5 +- t1 * 37.5.
  EXPECT_EQ(markdown_table(summaries, o),
            "| group | variant | seeds | iterations | final eval return | best eval return | AUC "
            "(mean eval return) | mean of the last 2 evaluations | first evaluation >= -200, per "
            "seed |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---|\n"
            "| p | C-DACN-G | 2 | 30 | -145.0000 ± 571.7792 | -140.0000 ± 508.2482 | -180.0000 ± "
            "169.4161 | -162.5000 ± 476.4827 | 20 10 (2 of 2) |\n");
  EXPECT_EQ(per_seed_table(summaries, o),
            "| group | variant | seed | iterations | final eval return | best eval return | AUC "
            "(mean eval return) | mean of the last 2 evaluations | first evaluation >= -200 |\n"
            "|---|---|---|---:|---:|---:|---:|---:|---:|\n"
            "| p | C-DACN-G | seed0 | 30 | -100.0000 | -100.0000 | -166.6667 | -125.0000 | 20 |\n"
            "| p | C-DACN-G | seed1 | 30 | -190.0000 | -180.0000 | -193.3333 | -200.0000 | 10 |\n");
  // A level one seed never reaches.
  o.summary = {{}, -120.0};
  const auto later = summarize_grid(scan_grid(dir.path(), {}, o.metric), notes, o.summary);
  EXPECT_NE(markdown_table(later, o).find("| 30 never (1 of 2) |\n"), std::string::npos)
      << markdown_table(later, o);
  const std::string md = results_markdown("g", later, {}, "", o);
  EXPECT_NE(md.find("final: evaluation return at that evaluation"), std::string::npos) << md;
  EXPECT_NE(md.find("\n## Per seed\n\n| group | variant | seed |"), std::string::npos) << md;
  o.per_seed = false;
  EXPECT_EQ(results_markdown("g", later, {}, "", o).find("## Per seed"), std::string::npos);
}

TEST(Figures, TheFirstPanelAndTheDataFilesNameTheMetric) {
  TempDir dir;
  return_grid(dir.path());
  std::vector<std::string> notes;
  const auto summaries = summarize_grid(scan_grid(dir.path(), {}, kEvalReturn), notes);
  const std::vector<Figure> figures = plan_figures(summaries, kEvalReturn);
  ASSERT_EQ(figures.size(), 1u);
  const std::string script = gnuplot_script(figures[0]);
  EXPECT_NE(script.find("set title 'evaluation return (greedy evaluation)'\n"
                        "set ylabel 'evaluation return'\n"),
            std::string::npos)
      << script;
  EXPECT_EQ(script.find("average reward"), std::string::npos) << script;
  const std::string data = data_text(summaries[0], kEvalReturn);
  EXPECT_NE(data.find("# iteration return_mean return_lower return_upper q_mean"),
            std::string::npos)
      << data;
  // Iteration 30: -100 and -190, mean -145, CI t1 * 45.
  EXPECT_NE(data.find("\n30 -145 -716.7792131 426.7792131 0 0 0\n"), std::string::npos) << data;
  EXPECT_NE(data_text(summaries[0]).find("# iteration reward_mean reward_lower"),
            std::string::npos);
}

// Which learner made each run: learner.txt's name in the per-seed table ("-" for a run from
// before the file); a damaged file is an error naming it.
TEST(Table, ThePerSeedTableSaysWhichLearnerMadeEachRun) {
  TempDir dir;
  return_grid(dir.path());
  std::vector<std::string> notes;
  const auto table = [&] { return per_seed_table(summarize_grid(scan_grid(dir.path()), notes)); };
  EXPECT_EQ(table().find("learner"), std::string::npos);  // no run recorded one
  write(dir.path() / "p/C-DACN-G/seed1/learner.txt", "fused\n");
  const std::string t = table();
  EXPECT_NE(
      t.find("| AUC (mean avg reward/step) | learner |\n|---|---|---|---:|---:|---:|---:|---|\n"),
      std::string::npos)
      << t;
  EXPECT_NE(t.find("| seed0 | 30 | -0.5000 | -0.5000 | -0.8333 | - |\n"), std::string::npos) << t;
  EXPECT_NE(t.find("| seed1 | 30 | -0.9500 | -0.9000 | -0.9667 | fused |\n"), std::string::npos)
      << t;
  EXPECT_EQ(read_learner(dir.path() / "p/C-DACN-G/seed1"), "fused");
  EXPECT_EQ(read_learner(dir.path() / "p/C-DACN-G/seed0"), "");
  write(dir.path() / "p/C-DACN-G/seed0/learner.txt", "libtorch");  // no newline: fine
  EXPECT_EQ(read_learner(dir.path() / "p/C-DACN-G/seed0"), "libtorch");
  write(dir.path() / "p/C-DACN-G/seed0/learner.txt",
        "fuse\x01"
        "d\n");
  const std::string e = error_of([&] { scan_grid(dir.path()); });
  EXPECT_NE(e.find("learner.txt' holds 'fuse\\x01d', not a learner's name (fused or libtorch)"),
            std::string::npos)
      << e;
}
