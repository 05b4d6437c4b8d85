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

std::string md_cell(const std::string& s) { return md_escape(s, "|"); }

std::string md_link_target(const std::string& path) {
  if (path.find_first_of(" ()<>\\") == std::string::npos) return path;
  return "<" + md_escape(path, "<>") + ">";
}

}  // namespace

std::string format_estimate(const Estimate& e) {
  return e.ci ? fixed4(e.mean) + " ± " + fixed4(*e.ci) : fixed4(e.mean) + " (no CI)";
}

std::string markdown_table(const std::vector<VariantSummary>& summaries) {
  // The column of actions at the bound appears once any variant logged it (runs from before
  // the column show "-").
  bool saturation = false;
  for (const VariantSummary& s : summaries) saturation = saturation || s.final_saturated;
  std::string t =
      "| group | variant | seeds | iterations | final avg reward/step | best avg reward/step "
      "| AUC (mean avg reward/step) |" +
      std::string(saturation ? " final share of actions at the bound |" : "") + "\n" +
      "|---|---|---:|---:|---:|---:|---:|" + (saturation ? "---:|" : "") + "\n";
  for (const VariantSummary& s : summaries) {
    t += "| " + md_cell(s.group) + " | " + md_cell(s.name) + " | " +
         std::to_string(s.seeds_used()) + " | " + std::to_string(s.iterations.back()) + " | " +
         format_estimate(s.final_reward) + " | " + format_estimate(s.best_reward) + " | " +
         format_estimate(s.auc) + " |";
    if (saturation)
      t +=
          " " + (s.final_saturated ? format_estimate(*s.final_saturated) : std::string("-")) + " |";
    t += "\n";
  }
  return t;
}

std::string results_markdown(const std::string& grid_label,
                             const std::vector<VariantSummary>& summaries,
                             const std::vector<FigureLink>& figures,
                             const std::string& aggregate_png) {
  std::string md = "# Results: " + grid_label + "\n\n";
  md +=
      "Each cell is the mean over seeds ± the half-width of its 95% confidence interval "
      "(Student's t with n - 1 degrees of freedom; \"no CI\" with one seed). A variant uses the "
      "evaluations all its seeds have; `iterations` is the last of them. final: average reward "
      "per step at that evaluation; best: the highest average reward per step over the "
      "evaluations; AUC: the mean of average reward per step over the evaluations (area under "
      "the learning curve divided by its length). See docs/report.md.\n\n";
  md += markdown_table(summaries);
  if (const std::string aggregate = aggregate_markdown(summaries); !aggregate.empty()) {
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
