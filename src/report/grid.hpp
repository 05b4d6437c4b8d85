#pragma once
// A grid directory of training runs, read into memory (docs/report.md):
//
//   GRID/<group>/<variant>/seed<K>/metrics.csv   (and config.toml, which the report does not need)
//
// <group> is an environment set-up (acrobot-state, bounce-pixels, ...); <variant> is a variant
// name (agent/variant.hpp): a thesis variant (C-DACN-<rule> consolidated, DACN-<rule> separate)
// or a reference algorithm (DDPG, TD3, C-TD3-S, ...). A directory with another name is read as
// a reference too.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "agent/variant.hpp"
#include "report/metric.hpp"

namespace cdacn::report {

// The columns the report reads from metrics.csv, by name (others are ignored).
struct Curve {
  std::vector<std::int64_t> iteration;  // strictly increasing
  std::vector<double> score;            // the report's metric (report/metric.hpp) per evaluation
  std::vector<double> avg_q;            // average Q(s, pi(s)) of the evaluation
  // The share of the greedy actions at the tanh bound, one per row; empty when the file has
  // no saturated_fraction column (runs written before it).
  std::vector<double> saturated_fraction;
  std::size_t size() const { return iteration.size(); }
};

// Reads metrics.csv: a header naming at least iteration, the metric's column (avg_reward by
// default) and avg_q, then one row per evaluation. Blank lines are skipped. Error naming the file
// and the 1-based line for a missing column, a row with the wrong number of fields, a value that is
// not a number (or not an integer iteration), NaN/inf in a column it reads, or iterations that do
// not increase. Except on the last line if it has no newline (a run writing it now): that line is
// left out, with a note in `notes` (if given).
Curve read_metrics(const std::filesystem::path& csv, std::vector<std::string>* notes = nullptr,
                   const Metric& metric = kAvgReward);

enum class Architecture { Consolidated, Separate, Reference };

// Which figure a variant's lines belong to: a thesis variant's architecture (C-DACN-TD ->
// Consolidated, DACN-G -> Separate); Reference for every other algorithm (DDPG, C-TD3-S, ...)
// and for a directory name that is not a variant name (nullopt: A2C, C-DACN-X, ...).
Architecture architecture_of(const std::optional<agent::Variant>& variant);
std::string architecture_name(Architecture a);  // "consolidated", "separate", "reference"

struct SeedRun {
  std::string seed;  // the directory name, "seed0"
  int seed_number = 0;
  std::filesystem::path dir;
  Curve curve;  // at least one row
  // learner.txt's update backend, "fused" or "libtorch" (docs/training.md); empty for a run
  // made before the file existed.
  std::string learner;
};

// A run's learner.txt: "" if absent; Error naming the file if it holds anything but one of
// the trainer's names (fused, libtorch) on one line.
std::string read_learner(const std::filesystem::path& run_dir);

// One variant's runs in one group.
struct VariantRuns {
  std::string group, name;                // name: the directory name
  std::optional<agent::Variant> variant;  // agent::Variant::try_parse(name)
  std::vector<SeedRun> runs;              // ordered by seed number; at least one
};

struct Grid {
  std::filesystem::path dir;
  std::vector<VariantRuns> variants;  // ordered by group, then display_before
  // What was left out and why (a run without rows, a directory that is not a run, ...),
  // one line each, for stderr.
  std::vector<std::string> notes;
};

// Scans GRID. `exclude` (e.g. the report's own output folder inside GRID) is skipped; so are
// hidden entries and plain files. Error for a missing or unreadable GRID, a grid with no run
// that has rows, and every malformed metrics.csv (read_metrics with `metric`).
Grid scan_grid(const std::filesystem::path& dir, const std::filesystem::path& exclude = {},
               const Metric& metric = kAvgReward);

// Several grids read as one (`cdacn report A B`): their variants together, ordered by group and
// then display_before, their notes in order. A variant of one group found in several grids has
// all their seeds (seeds 0 in one grid, 1 and 2 in another); the same seed of a variant in two
// grids is an error naming both. `dir` is the first grid's.
Grid merge_grids(std::vector<Grid> grids);

// Sort key within a group: consolidated S, TD, G, H (each before its -summed form), then the
// same for separate, then references by name (those without -summed first).
bool display_before(const VariantRuns& a, const VariantRuns& b);

}  // namespace cdacn::report
