// cdacn report: one or more grid directories of training runs -> figures (PNG, via gnuplot) and a
// markdown results table (docs/report.md).
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/error.hpp"
#include "report/plot.hpp"
#include "report/report.hpp"

namespace cdacn::cli {

namespace {

struct ReportCliOptions {
  std::vector<std::string> grids;
  std::string out;
  bool force = false;
};

// CDACN_GNUPLOT_TIMEOUT: seconds one figure may take (default 120), for a slow machine or a
// test's fake gnuplot.
double gnuplot_timeout() {
  const char* v = std::getenv(report::kGnuplotTimeoutVariable);
  if (!v || !*v) return report::kGnuplotTimeoutSeconds;
  const std::string where = std::string(report::kGnuplotTimeoutVariable);
  const double seconds = parse_real(v, where);
  if (!(seconds > 0) || seconds > 1e6)
    throw Error(where + ": " + std::string(v) + " is outside (0, 1000000] seconds");
  return seconds;
}

int run(const ReportCliOptions& o) {
  report::ReportOptions options;
  for (const std::string& g : o.grids) options.grids.emplace_back(g);
  options.out = o.out;
  options.force = o.force;
  options.gnuplot_timeout = gnuplot_timeout();
  const report::ReportResult r = report::make_report(options);
  for (const std::string& note : r.notes) std::cerr << "cdacn: note: " << note << "\n";
  std::cout << r.markdown;
  std::cerr << "cdacn: wrote " << r.figures << " figure(s) and results.md to " << r.out.string()
            << "\n";
  return kExitOk;
}

}  // namespace

void add_report_command(CLI::App& app, int& status) {
  auto o = std::make_shared<ReportCliOptions>();
  auto* cmd = app.add_subcommand(
      "report",
      "figures (average reward and Q vs iteration) and a results table of one or more grids");
  cmd->add_option("GRID", o->grids,
                  "grid directories, read as one: GRID/<group>/<variant>/seed<K>/metrics.csv")
      ->required();
  cmd->add_option("--out", o->out,
                  "output folder (default GRID/report; required with several grids)")
      ->type_name("DIR");
  cmd->add_flag("--force", o->force, "overwrite existing report files");
  cmd->callback([o, &status] { status = run(*o); });
}

}  // namespace cdacn::cli
