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
#include "report/metric.hpp"
#include "report/plot.hpp"
#include "report/report.hpp"

namespace cdacn::cli {

namespace {

struct ReportCliOptions {
  std::vector<std::string> grids;
  std::string out;
  bool force = false;
  std::string metric = std::string(report::kAvgReward.column);
  std::string last, threshold;  // "" when not given
  bool per_seed = false;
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
  try {
    options.table.metric = report::metric_named(o.metric);
  } catch (const Error& e) {
    throw Error("--metric: " + std::string(e.what()));
  }
  if (!o.last.empty())
    options.table.summary.last =
        static_cast<std::size_t>(parse_integer(o.last, "--last", 1, 1000000));
  if (!o.threshold.empty())
    options.table.summary.threshold = parse_real(o.threshold, "--threshold");
  options.table.per_seed = o.per_seed;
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
  cmd->add_option("--metric", o->metric,
                  "the metrics.csv column every table and figure measures: avg_reward (the "
                  "thesis's average reward per step) or eval_return (the mean return of whole "
                  "evaluation episodes)")
      ->type_name("NAME")
      ->default_str(o->metric);
  cmd->add_option("--last", o->last,
                  "add the mean of each seed's last K evaluations (a steadier final score)")
      ->type_name("K");
  cmd->add_option("--threshold", o->threshold,
                  "add each seed's first evaluation whose score is at least X")
      ->type_name("X");
  cmd->add_flag("--per-seed", o->per_seed, "add a table with one row per seed");
  cmd->callback([o, &status] { status = run(*o); });
}

}  // namespace cdacn::cli
