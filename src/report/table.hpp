#pragma once
// The results table: one markdown row per group and variant (docs/report.md).
#include <string>
#include <vector>

#include "report/summary.hpp"

namespace cdacn::report {

// "0.0194 ± 0.0180" (mean ± 95% CI half-width), or "0.0271 (no CI)" for one seed.
std::string format_estimate(const Estimate& e);

// Header, alignment row and one row per summary, in the given order (scan_grid's: group by
// name, then consolidated S TD G H, separate S TD G H, references). Lines end in '\n'.
std::string markdown_table(const std::vector<VariantSummary>& summaries);

// The whole results.md: a title naming `grid_label`, what the columns mean, the table, and
// the figures (file names relative to results.md) under one heading per group.
struct FigureLink {
  std::string group, caption, png;
};
// `aggregate_png`: the aggregate statistics' figure, shown after their section ("" for none).
std::string results_markdown(const std::string& grid_label,
                             const std::vector<VariantSummary>& summaries,
                             const std::vector<FigureLink>& figures,
                             const std::string& aggregate_png = "");

}  // namespace cdacn::report
