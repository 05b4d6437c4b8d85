#pragma once
// Figures in the layout of the thesis's Figures 7 and 8, drawn by gnuplot (Debian package
// gnuplot-nox): per group and architecture one PNG with two panels (the report's metric,
// average reward per step by default, and average Q against iteration), one line per rule, mean
// over seeds with a shaded 95% CI band; the group's reference algorithms dashed in each. The data
// files and the .gp script stay next to the PNG, so `cd OUT && gnuplot NAME.gp` draws it again.
#include <filesystem>
#include <string>
#include <vector>

#include "report/metric.hpp"
#include "report/summary.hpp"

namespace cdacn::report {

struct Figure {
  std::string group;
  Architecture architecture;  // Consolidated or Separate; Reference for a group of only references
  std::string stem;           // "acrobot-state-consolidated": stem.png, stem.gp
  std::string title;
  std::vector<const VariantSummary*> lines;  // the architecture's rules, then references
  Metric metric = kAvgReward;                // what the first panel shows
};

// One figure per group and architecture present; references join each figure of their
// group (and get one of their own if the group has no thesis variant).
std::vector<Figure> plan_figures(const std::vector<VariantSummary>& summaries,
                                 const Metric& metric = kAvgReward);

// The data file of a variant, relative to the report folder: data/<group>/<variant>.dat.
std::filesystem::path data_file(const VariantSummary& s);
// Its text: a comment header, then per evaluation
// "iteration reward_mean reward_lower reward_upper q_mean q_lower q_upper" (lower = upper =
// mean with one seed; "return_mean ..." for eval_return: the metric's data_id).
std::string data_text(const VariantSummary& s, const Metric& metric = kAvgReward);

// The gnuplot script for a figure (paths relative to the report folder).
std::string gnuplot_script(const Figure& f);

// The executable `program` (a path, or a name looked up in PATH); Error if it is missing,
// telling how to install gnuplot.
std::filesystem::path find_gnuplot(const std::string& program);

// How long one figure may take before gnuplot is killed (a hung gnuplot would hang the report),
// and the environment variable `cdacn report` reads to change it (seconds, > 0).
inline constexpr double kGnuplotTimeoutSeconds = 120;
inline constexpr const char* kGnuplotTimeoutVariable = "CDACN_GNUPLOT_TIMEOUT";

// Runs `gnuplot script` in `dir`. Error with gnuplot's first error line if it fails or does
// not exit normally, and Error naming the figure if it has not finished after
// `timeout_seconds` (it is killed, with anything it started); what it says on success
// (warnings) goes to `notes`.
void run_gnuplot(const std::filesystem::path& gnuplot, const std::filesystem::path& dir,
                 const std::string& script, std::vector<std::string>& notes,
                 double timeout_seconds = kGnuplotTimeoutSeconds);

}  // namespace cdacn::report
