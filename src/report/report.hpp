#pragma once
// `cdacn report`: one or more grid directories of runs -> figures (PNG via gnuplot, with their data
// and scripts) and results.md (docs/report.md).
#include <filesystem>
#include <string>
#include <vector>

#include "report/plot.hpp"
#include "report/table.hpp"

namespace cdacn::report {

struct ReportOptions {
  std::vector<std::filesystem::path> grids;         // read as one (merge_grids)
  std::filesystem::path out;                        // empty: GRID/report (one grid only)
  bool force = false;                               // overwrite existing report files
  std::string gnuplot = "gnuplot";                  // program name (looked up in PATH) or path
  double gnuplot_timeout = kGnuplotTimeoutSeconds;  // seconds one figure may take
  // The metric every table and figure measures, the extra columns (--last K, --threshold X)
  // and the per-seed table (--per-seed).
  TableOptions table;
};

struct ReportResult {
  std::filesystem::path out;
  std::string markdown;                      // the text of results.md
  std::vector<std::filesystem::path> files;  // every file written
  std::vector<std::string> notes;            // runs left out, seeds cut short, gnuplot warnings
  std::size_t figures = 0;
};

// Scans the grids, checks before writing anything that gnuplot exists and that no file it
// would write exists (unless force; Error "'FILE' already exists (use --force ...)"), then
// writes OUT/data/<group>/<variant>.dat, OUT/<group>-<architecture>.gp and .png per figure
// and, last, OUT/results.md.
// Error for no grid, several without an output folder, --last 0, or a NaN/inf threshold.
ReportResult make_report(const ReportOptions& options);

}  // namespace cdacn::report
