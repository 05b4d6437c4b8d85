#pragma once
// The results table: one markdown row per group and variant (docs/report.md).
#include <string>
#include <vector>

#include "report/metric.hpp"
#include "report/summary.hpp"

namespace cdacn::report {

// What the tables show: the metric they measure, the columns asked for beyond final, best and
// AUC (the summaries were made with the same SummaryOptions), and whether a row per seed follows.
struct TableOptions {
  Metric metric = kAvgReward;
  SummaryOptions summary;
  bool per_seed = false;
};

// A name from a folder as the text of a Markdown table cell: '|' and '\' escaped, so a group
// called "a|b" stays one cell.
std::string markdown_cell(const std::string& s);

// "0.0194 ± 0.0180" (mean ± 95% CI half-width), or "0.0271 (no CI)" for one seed.
std::string format_estimate(const Estimate& e);

// Header, alignment row and one row per summary, in the given order (scan_grid's: group by
// name, then consolidated S TD G H, separate S TD G H, references). With summary.last a column
// of the mean of the last K evaluations, with summary.threshold one of each seed's first
// evaluation at it ("4000 never 6000 (2 of 3)"). Lines end in '\n'.
std::string markdown_table(const std::vector<VariantSummary>& summaries,
                           const TableOptions& options = {});

// One row per seed of every summary: final, best, AUC and the asked-for columns, each the
// seed's own value. Lines end in '\n'.
std::string per_seed_table(const std::vector<VariantSummary>& summaries,
                           const TableOptions& options = {});

// The whole results.md: a title naming `grid_label`, what the columns mean, the table, the
// per-seed table if asked for, the aggregate statistics, and the figures (file names relative
// to results.md) under one heading per group.
struct FigureLink {
  std::string group, caption, png;
};
// `aggregate_png`: the aggregate statistics' figure, shown after their section ("" for none).
std::string results_markdown(const std::string& grid_label,
                             const std::vector<VariantSummary>& summaries,
                             const std::vector<FigureLink>& figures,
                             const std::string& aggregate_png = "",
                             const TableOptions& options = {});

}  // namespace cdacn::report
