#include "report/aggregate_table.hpp"

#include <algorithm>
#include <cstdio>
#include <map>
#include <optional>

#include "report/aggregate.hpp"
#include "report/difference.hpp"
#include "report/stats.hpp"
#include "report/table.hpp"

namespace cdacn::report {

namespace {

std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  std::string s = buf;
  if (s.find_first_not_of("-0.") == std::string::npos && s[0] == '-') s.erase(0, 1);  // no "-0"
  return s;
}

std::string cell(const Interval& i, int digits) {
  return fixed(i.point, digits) + " [" + fixed(i.lower, digits) + ", " + fixed(i.upper, digits) +
         "]";
}

// The thesis variants by name, and per group each variant's final scores.
struct Scores {
  std::vector<std::string> groups, variants;                             // in the summaries' order
  std::map<std::string, std::map<std::string, std::vector<double>>> by;  // group -> name -> runs
  std::map<std::string, const VariantSummary*> any;  // name -> one of its summaries
};

Scores scores_of(const std::vector<VariantSummary>& summaries) {
  Scores s;
  for (const VariantSummary& v : summaries) {
    if (!v.variant || v.variant->algorithm != agent::Algorithm::Thesis) continue;
    if (!s.by.count(v.group)) s.groups.push_back(v.group);
    if (!s.any.count(v.name)) {
      s.variants.push_back(v.name);
      s.any[v.name] = &v;
    }
    s.by[v.group][v.name] = v.finals();
  }
  return s;
}

// Every variant's runs of `group` normalised together, by name.
std::map<std::string, std::vector<double>> normalised(const Scores& s, const std::string& group) {
  std::vector<std::string> names;
  std::vector<std::vector<double>> runs;
  for (const auto& [name, finals] : s.by.at(group)) {
    names.push_back(name);
    runs.push_back(finals);
  }
  const auto n = min_max_normalized(runs);
  std::map<std::string, std::vector<double>> out;
  for (std::size_t i = 0; i < names.size(); ++i) out[names[i]] = n[i];
  return out;
}

// A label as one whitespace-free data field (gnuplot splits data lines at blanks).
std::string data_label(const std::string& s) {
  std::string out;
  for (char c : s)
    out += (c == ' ' || c == '\t' || c == '"' || static_cast<unsigned char>(c) < 0x20) ? '_' : c;
  return out;
}

// Only groups where two or more thesis variants ran take part in a variant's IQM over all
// groups: normalised over one variant's own seeds, a group's scores would place its worst seed
// at 0 and its best at 1 whatever they were, saying nothing between variants.
bool in_all_groups_iqm(const Scores& s, const std::string& group) {
  return s.by.at(group).size() >= 2;
}

// Each variant's IQM over all groups (normalised), in the summaries' order. A variant that ran
// in no group taking part has no interval.
std::vector<std::pair<std::string, std::optional<Interval>>> all_groups_iqm(const Scores& s,
                                                                            std::uint64_t seed) {
  std::map<std::string, std::map<std::string, std::vector<double>>> norm;
  for (const auto& g : s.groups)
    if (in_all_groups_iqm(s, g)) norm[g] = normalised(s, g);
  std::vector<std::pair<std::string, std::optional<Interval>>> out;
  for (const auto& name : s.variants) {
    TaskScores all;
    for (const auto& g : s.groups)  // in the summaries' order, as the bootstrap draws them
      if (norm.count(g) && norm.at(g).count(name)) all.push_back(norm.at(g).at(name));
    out.emplace_back(name, all.empty() ? std::nullopt : std::optional(iqm_interval(all, seed)));
  }
  return out;
}

// A rule's consolidated and separate variants, where both ran in some group.
struct RulePair {
  std::string rule, consolidated, separate;
};

std::vector<RulePair> rule_pairs(const Scores& s) {
  std::vector<RulePair> out;
  for (const auto& name : s.variants) {
    const agent::Variant& v = *s.any.at(name)->variant;
    if (!v.consolidated || v.summed) continue;
    agent::Variant separate = v;
    separate.consolidated = false;
    const std::string other = separate.to_string();
    for (const auto& g : s.groups)
      if (s.by.at(g).count(name) && s.by.at(g).count(other)) {
        out.push_back({agent::to_string(v.rule), name, other});
        break;
      }
  }
  return out;
}

// Each rule's P(C-DACN > DACN) over the groups where both ran, and the seed pairs behind it in
// each of those groups (consolidated seeds x separate seeds, in the summaries' order).
struct Improvement : RulePair {
  Interval all;
  std::vector<std::size_t> pairs_per_group;
};

std::vector<Improvement> all_groups_improvement(const Scores& s, std::uint64_t seed) {
  std::vector<Improvement> out;
  for (const RulePair& p : rule_pairs(s)) {
    TaskScores x, y;
    std::vector<std::size_t> pairs;
    for (const auto& g : s.groups) {
      const auto& runs = s.by.at(g);
      if (!runs.count(p.consolidated) || !runs.count(p.separate)) continue;
      x.push_back(runs.at(p.consolidated));
      y.push_back(runs.at(p.separate));
      pairs.push_back(x.back().size() * y.back().size());
    }
    out.push_back({p, improvement_interval(x, y, seed), pairs});
  }
  return out;
}

std::string iqm_rows(const Scores& s, std::uint64_t seed) {
  std::string t = "| variant |";
  for (const auto& g : s.groups) t += " " + markdown_cell(g) + " |";
  t += " all groups (normalised) |\n|---|";
  for (std::size_t i = 0; i <= s.groups.size(); ++i) t += "---:|";
  t += "\n";
  for (const auto& [name, all] : all_groups_iqm(s, seed)) {
    t += "| " + name + " |";
    for (const auto& g : s.groups) {
      const auto it = s.by.at(g).find(name);
      t += it == s.by.at(g).end() ? std::string(" - |")
                                  : " " + cell(iqm_interval({it->second}, seed), 4) + " (" +
                                        std::to_string(it->second.size()) + ") |";
    }
    t += all ? " " + cell(*all, 3) + " |\n" : std::string(" - |\n");
  }
  return t;
}

std::string improvement_rows(const Scores& s, std::uint64_t seed) {
  const std::vector<Improvement> rows = all_groups_improvement(s, seed);
  if (rows.empty()) return "";
  std::string t = "| rule |";
  for (const auto& g : s.groups) t += " " + markdown_cell(g) + " |";
  t += " all groups |\n|---|";
  for (std::size_t i = 0; i <= s.groups.size(); ++i) t += "---:|";
  t += "\n";
  for (const Improvement& r : rows) {
    t += "| " + r.rule + " (" + r.consolidated + " > " + r.separate + ") |";
    for (const auto& g : s.groups) {
      const auto& runs = s.by.at(g);
      t += !runs.count(r.consolidated) || !runs.count(r.separate)
               ? std::string(" - |")
               : " " +
                     cell(improvement_interval({runs.at(r.consolidated)}, {runs.at(r.separate)},
                                               seed),
                          2) +
                     " |";
    }
    t += " " + cell(r.all, 2) + " |\n";
  }
  return t;
}

// The cells after a difference's seed counts: mean(x) - mean(y), Welch's interval, whether it
// separates (naming the higher side) and, where it does not, the seeds per side that would at
// the observed spread. "needs 2 or more seeds of each" with fewer.
std::string difference_cells(const std::vector<double>& x, const std::vector<double>& y,
                             const std::string& x_name, const std::string& y_name) {
  if (x.size() < 2 || y.size() < 2)
    return fixed(estimate(x).mean - estimate(y).mean, 4) +
           " | - | needs 2 or more seeds of each | - |";
  const Difference d = welch_difference(x, y);
  std::string t = fixed(d.mean, 4) + " | [" + fixed(d.lower, 4) + ", " + fixed(d.upper, 4) + "] | ";
  if (d.separated()) return t + "yes: " + (d.mean > 0 ? x_name : y_name) + " higher | - |";
  const std::optional<int> n = seeds_to_separate(d.mean, *estimate(x).sd, *estimate(y).sd);
  return t + "no | " +
         (n             ? std::to_string(*n)
          : d.mean == 0 ? std::string("never (equal means)")
                        : "more than " + std::to_string(kSeedCap)) +
         " |";
}

// Per rule and group, C-DACN's mean final score minus DACN's with Welch's interval, and where
// that holds 0 the seeds per variant that would separate it at the observed spread.
std::string difference_rows(const Scores& s) {
  std::string t;
  for (const RulePair& r : rule_pairs(s))
    for (const auto& g : s.groups) {
      const auto& runs = s.by.at(g);
      if (!runs.count(r.consolidated) || !runs.count(r.separate)) continue;
      const std::vector<double>&x = runs.at(r.consolidated), &y = runs.at(r.separate);
      t += "| " + r.rule + " | " + markdown_cell(g) + " | " + std::to_string(x.size()) + " + " +
           std::to_string(y.size()) + " | " + difference_cells(x, y, "C-DACN", "DACN") + "\n";
    }
  if (t.empty()) return "";
  return "| rule | group | seeds (C-DACN + DACN) | C-DACN - DACN, final | 95% interval (Welch) | "
         "separated | seeds of each to separate at this spread "
         "|\n|---|---|---:|---:|---:|---|---:|\n" +
         t;
}

// Per environment with both a "<env>-pixels" and a "<env>-state" group, and per thesis variant
// in both, the pixel runs' mean final score minus the state runs' (the same cell from pixels
// and from state; issue 30: "how the pixel results compare with the state results").
std::string observation_rows(const Scores& s) {
  const std::string pixels = "-pixels";
  std::string t;
  for (const auto& g : s.groups) {
    if (g.size() <= pixels.size() || g.compare(g.size() - pixels.size(), pixels.size(), pixels))
      continue;
    const std::string env = g.substr(0, g.size() - pixels.size()), state = env + "-state";
    if (!s.by.count(state)) continue;
    for (const std::string& name : s.variants) {
      const auto &p = s.by.at(g), &q = s.by.at(state);
      if (!p.count(name) || !q.count(name)) continue;
      const std::vector<double>&x = p.at(name), &y = q.at(name);
      t += "| " + name + " | " + markdown_cell(env) + " | " + std::to_string(x.size()) + " + " +
           std::to_string(y.size()) + " | " + difference_cells(x, y, "pixels", "state") + "\n";
    }
  }
  if (t.empty()) return "";
  return "| variant | environment | seeds (pixels + state) | pixels - state, final | 95% interval "
         "(Welch) | separated | seeds of each to separate at this spread "
         "|\n|---|---|---:|---:|---:|---|---:|\n" +
         t;
}

}  // namespace

std::string aggregate_data_file() { return "data/aggregate.dat"; }

namespace {
std::string aggregate_gnuplot_script(bool with_improvement, const Metric& metric);
}  // namespace

namespace {
// How many runs an "all groups" interval rests on, per group taking part, joined by '+' ("3+1":
// three seeds in one group, one in the other). The figure prints it beside each label, since a
// group with one seed (or one pair) adds no seed-to-seed spread to the bootstrap: its interval is
// then narrower than the runs can support.
std::string counts_field(const std::vector<std::size_t>& per_group) {
  std::string out;
  for (const std::size_t n : per_group) out += (out.empty() ? "" : "+") + std::to_string(n);
  return out;
}

std::string seeds_per_group(const Scores& s, const std::string& name) {
  std::vector<std::size_t> n;
  for (const auto& g : s.groups)
    if (in_all_groups_iqm(s, g) && s.by.at(g).count(name)) n.push_back(s.by.at(g).at(name).size());
  return counts_field(n);
}
}  // namespace

AggregateFigure aggregate_figure(const std::vector<VariantSummary>& summaries, const Metric& metric,
                                 std::uint64_t seed) {
  const Scores s = scores_of(summaries);
  const auto iqm = all_groups_iqm(s, seed);
  // Nothing to draw where no group holds two thesis variants (then no rule has both sides).
  if (std::none_of(iqm.begin(), iqm.end(), [](const auto& r) { return r.second.has_value(); }))
    return {};
  const auto line = [](const std::string& label, const Interval& i, const std::string& counts) {
    return data_label(label) + " " + fixed(i.point, 6) + " " + fixed(i.lower, 6) + " " +
           fixed(i.upper, 6) + " " + counts + "\n";
  };
  std::string t =
      "# cdacn report: aggregate statistics over all groups (docs/report.md)\n"
      "# block 0: variant iqm lower upper seeds-per-group (final scores min-max normalised per "
      "group)\n";
  for (const auto& [name, all] : iqm)
    if (all) t += line(name, *all, seeds_per_group(s, name));
  const auto poi = all_groups_improvement(s, seed);
  if (!poi.empty()) {
    t += "\n\n# block 1: rule P(C-DACN > DACN) lower upper seed-pairs-per-group\n";
    for (const auto& r : poi) t += line(r.rule, r.all, counts_field(r.pairs_per_group));
  }
  return {t, aggregate_gnuplot_script(!poi.empty(), metric)};
}

namespace {
std::string aggregate_gnuplot_script(bool with_improvement, const Metric& metric) {
  std::string g =
      "# cdacn report: aggregate statistics over all groups (docs/report.md)\n"
      "# Draw again from this folder: gnuplot aggregate.gp\n"
      "if (strstrt(GPVAL_TERMINALS, ' pngcairo ') > 0) {\n"
      "  set terminal pngcairo size 1650,600 font 'sans,11' noenhanced\n"
      "} else {\n"
      "  set terminal png truecolor size 1650,600 noenhanced\n"
      "}\n"
      "set output 'aggregate.png'\n"
      "set multiplot layout 1,2 title 'Aggregate statistics over all groups: points, and 95% "
      "stratified-bootstrap intervals' font ',13'\n"
      "set grid xtics\n"
      "set border 3\n"
      "set tics nomirror\n"
      "set offsets 0, 0, 0.5, 0.5\n"
      "set title 'IQM of the final " +
      std::string(metric.name) +
      " (min-max normalised per group)'\n"
      "set xrange [-0.05:1.05]\n"
      "set label 1 '(seeds 3+1): seeds per group behind an interval; (pairs 9+1): seed pairs per "
      "group. A group with one seed or one pair adds no spread: its interval is narrower than "
      "the runs support' at "
      "screen 0.5, screen 0.03 center font ',10'\n"
      "set bmargin 5\n"
      "plot 'data/aggregate.dat' index 0 using 2:0:3:4:ytic(strcol(1).' (seeds '.strcol(5).')') "
      "with xerrorbars pt 7 ps 1.3 lc rgb '#1f77b4' notitle\n"
      "unset label 1\n";
  if (with_improvement)
    g += "set title 'P(C-DACN > DACN) per rule: above 0.5 favours consolidation'\n"
         "set xrange [-0.05:1.05]\n"
         "set arrow 1 from 0.5, graph 0 to 0.5, graph 1 nohead dt 2 lc rgb '#7f7f7f'\n"
         "plot 'data/aggregate.dat' index 1 using 2:0:3:4:ytic(strcol(1).' (pairs '.strcol(5)."
         "')') with xerrorbars pt 7 ps 1.3 lc rgb '#d62728' notitle\n";
  g += "unset multiplot\nunset output\n";
  return g;
}
}  // namespace

std::string aggregate_markdown(const std::vector<VariantSummary>& summaries, const Metric& metric,
                               std::uint64_t seed) {
  const Scores s = scores_of(summaries);
  if (s.variants.empty()) return "";
  std::string md =
      "## Aggregate statistics\n\n"
      "Interquartile mean (IQM) of the final " +
      std::string(metric.name) +
      " over a variant's seeds "
      "(the number of seeds in parentheses), with its 95% stratified-bootstrap interval in "
      "brackets (" +
      std::to_string(kBootstrapReps) + " resamples, seed " + std::to_string(seed) +
      "; Agarwal et al. 2021). \"all groups\": each group's scores min-max normalised over "
      "every thesis variant's runs there (groups holding one variant left out: '-' where a "
      "variant ran only in those), runs resampled within each group. See "
      "docs/report.md.\n\n" +
      iqm_rows(s, seed);
  const std::string poi = improvement_rows(s, seed);
  if (!poi.empty())
    md +=
        "\nProbability of improvement of consolidated over separate networks per rule, "
        "P(C-DACN > DACN): the share of seed pairs where the consolidated run's final score is "
        "higher (ties count half), averaged over the groups where both ran, with its 95% "
        "stratified-bootstrap interval. Above 0.5 favours consolidation; an interval that "
        "holds 0.5 does not tell the two apart.\n\n" +
        poi;
  const std::string diff = difference_rows(s);
  if (!diff.empty())
    md += "\nConsolidated minus separate per rule and group: the difference of the mean final " +
          std::string(metric.name) +
          " with Welch's 95% interval (unequal variances). Where the "
          "interval holds 0 the runs do not tell the two apart; the last column is the number of "
          "seeds of each variant whose interval would exclude 0 if the true difference and "
          "spreads were the ones observed (a planning figure, not a promise).\n\n" +
          diff;
  const std::string observation = observation_rows(s);
  if (!observation.empty())
    md +=
        "\nPixels minus state per variant, for each environment with both an `<env>-pixels` "
        "and an `<env>-state` group: the difference of the mean final " +
        std::string(metric.name) + " with Welch's 95% interval, read as the table above.\n\n" +
        observation;
  return md;
}

}  // namespace cdacn::report
