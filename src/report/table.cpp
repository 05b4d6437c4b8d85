#include "report/table.hpp"

#include <cstdio>
#include <string>

#include "report/aggregate_table.hpp"

namespace cdacn::report {

namespace {

std::string fixed4(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4f", v);
  std::string s = buf;
  if (s == "-0.0000") s = "0.0000";  // a tiny negative mean prints as zero, without a sign
  return s;
}

// Names from folder names are text in the Markdown, never markup: a table cell's '|' would
// split the row, a caption's ']' end the link text, a space or ')' end the link's target.
std::string md_escape(const std::string& s, const std::string& special) {
  std::string out;
  for (char c : s) {
    if (c == '\\' || special.find(c) != std::string::npos) out += '\\';
    out += c;
  }
  return out;
}

std::string md_link_target(const std::string& path) {
  if (path.find_first_of(" ()<>\\") == std::string::npos) return path;
  return "<" + md_escape(path, "<>") + ">";
}

}  // namespace

std::string markdown_cell(const std::string& s) { return md_escape(s, "|"); }

std::string format_estimate(const Estimate& e) {
  return e.ci ? fixed4(e.mean) + " ± " + fixed4(*e.ci) : fixed4(e.mean) + " (no CI)";
}

namespace {

std::string number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// A table's header row and its alignment row, built a column at a time.
struct TableHead {
  std::string head = "|", align = "|";
  void add(const std::string& name, const std::string& alignment) {
    head += " " + name + " |";
    align += alignment + "|";
  }
  std::string text() const { return head + "\n" + align + "\n"; }
};

// The columns of a table of scores: group, variant, `key` (seeds or seed), iterations, final,
// best, AUC in the metric's unit, then the asked-for ones (the threshold's name + `suffix`).
TableHead score_head(const TableOptions& o, const std::string& key, const std::string& key_align,
                     const std::string& suffix, const std::string& threshold_align) {
  const std::string unit(o.metric.short_name);
  TableHead h;
  h.add("group", "---");
  h.add("variant", "---");
  h.add(key, key_align);
  h.add("iterations", "---:");
  h.add("final " + unit, "---:");
  h.add("best " + unit, "---:");
  h.add("AUC (mean " + unit + ")", "---:");
  if (o.summary.last)
    h.add("mean of the last " + std::to_string(*o.summary.last) + " evaluations", "---:");
  if (o.summary.threshold)
    h.add("first evaluation >= " + number(*o.summary.threshold) + suffix, threshold_align);
  return h;
}

std::string first_reaching_cell(const SeedScores& seed) {
  return seed.first_reaching ? std::to_string(*seed.first_reaching) : std::string("never");
}

// Each seed's first evaluation at the threshold, then how many reached it: "4000 never (1 of 2)".
std::string threshold_cell(const VariantSummary& s) {
  std::string cell;
  int reached = 0;
  for (const SeedScores& seed : s.per_seed) {
    cell += (cell.empty() ? "" : " ") + first_reaching_cell(seed);
    reached += seed.first_reaching ? 1 : 0;
  }
  return cell + " (" + std::to_string(reached) + " of " + std::to_string(s.per_seed.size()) + ")";
}

}  // namespace

std::string markdown_table(const std::vector<VariantSummary>& summaries, const TableOptions& o) {
  // The column of actions at the bound appears once any variant logged it (runs from before
  // the column show "-").
  bool saturation = false;
  for (const VariantSummary& s : summaries) saturation = saturation || s.final_saturated;
  TableHead h = score_head(o, "seeds", "---:", ", per seed", "---");
  if (saturation) h.add("final share of actions at the bound", "---:");
  std::string t = h.text();
  for (const VariantSummary& s : summaries) {
    t += "| " + markdown_cell(s.group) + " | " + markdown_cell(s.name) + " | " +
         std::to_string(s.seeds_used()) + " | " + std::to_string(s.iterations.back()) + " | " +
         format_estimate(s.final_score) + " | " + format_estimate(s.best_score) + " | " +
         format_estimate(s.auc) + " |";
    if (o.summary.last) t += " " + (s.last_mean ? format_estimate(*s.last_mean) : "-") + " |";
    if (o.summary.threshold) t += " " + threshold_cell(s) + " |";
    if (saturation)
      t +=
          " " + (s.final_saturated ? format_estimate(*s.final_saturated) : std::string("-")) + " |";
    t += "\n";
  }
  return t;
}

std::string per_seed_table(const std::vector<VariantSummary>& summaries, const TableOptions& o) {
  // Which learner made each run, once any run recorded it (learner.txt; "-" before the file).
  bool learners = false;
  for (const VariantSummary& s : summaries)
    for (const SeedScores& seed : s.per_seed) learners = learners || !seed.learner.empty();
  TableHead h = score_head(o, "seed", "---", "", "---:");
  if (learners) h.add("learner", "---");
  std::string t = h.text();
  for (const VariantSummary& s : summaries)
    for (const SeedScores& seed : s.per_seed) {
      t += "| " + markdown_cell(s.group) + " | " + markdown_cell(s.name) + " | " +
           markdown_cell(seed.seed) + " | " + std::to_string(s.iterations.back()) + " | " +
           fixed4(seed.final_score) + " | " + fixed4(seed.best) + " | " + fixed4(seed.auc) + " |";
      if (o.summary.last) t += " " + (seed.last_mean ? fixed4(*seed.last_mean) : "-") + " |";
      if (o.summary.threshold) t += " " + first_reaching_cell(seed) + " |";
      if (learners) t += " " + (seed.learner.empty() ? std::string("-") : seed.learner) + " |";
      t += "\n";
    }
  return t;
}

std::string results_markdown(const std::string& grid_label,
                             const std::vector<VariantSummary>& summaries,
                             const std::vector<FigureLink>& figures,
                             const std::string& aggregate_png, const TableOptions& o) {
  const std::string name(o.metric.name);
  std::string md = "# Results: " + grid_label + "\n\n";
  md +=
      "Each cell is the mean over seeds ± the half-width of its 95% confidence interval "
      "(Student's t with n - 1 degrees of freedom; \"no CI\" with one seed). A variant uses the "
      "evaluations all its seeds have; `iterations` is the last of them. final: " +
      name + " at that evaluation; best: the highest " + name +
      " over the evaluations; AUC: the mean of " + name +
      " over the evaluations (area under the learning curve divided by its length)";
  if (o.summary.last)
    md += "; the mean of the last " + std::to_string(*o.summary.last) +
          " evaluations: each seed's " + name + " averaged over its last " +
          std::to_string(*o.summary.last) + " evaluations";
  if (o.summary.threshold)
    md += "; first evaluation >= " + number(*o.summary.threshold) +
          ": per seed, the iteration of its first evaluation (the untrained one at iteration 0 "
          "included) whose " +
          name + " is at least " + number(*o.summary.threshold) + ", \"never\" if none is";
  md += ". See docs/report.md.\n\n";
  md += markdown_table(summaries, o);
  if (o.per_seed) md += "\n## Per seed\n\n" + per_seed_table(summaries, o);
  if (const std::string aggregate = aggregate_markdown(summaries, o.metric); !aggregate.empty()) {
    md += "\n" + aggregate;
    if (!aggregate_png.empty())
      md += "\n![aggregate statistics over all groups](" + md_link_target(aggregate_png) + ")\n";
  }
  std::string group;
  for (const FigureLink& f : figures) {
    if (f.group != group) {
      md += "\n## " + f.group + "\n";
      group = f.group;
    }
    md += "\n![" + md_escape(f.caption, "[]") + "](" + md_link_target(f.png) + ")\n";
  }
  return md;
}

}  // namespace cdacn::report
