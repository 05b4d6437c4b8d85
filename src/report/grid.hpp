#pragma once
// A grid directory of training runs, read into memory (docs/report.md):
//
//   GRID/<group>/<variant>/seed<K>/metrics.csv   (and config.toml, which the report does not need)
//
// <group> is an environment set-up (acrobot-state, bounce-pixels, ...); <variant> is a thesis
// name (C-DACN-<rule> consolidated, DACN-<rule> separate) or a reference algorithm (DDPG, TD3).
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace cdacn::report {

// The columns the report reads from metrics.csv, by name (others are ignored).
struct Curve {
  std::vector<std::int64_t> iteration;  // strictly increasing
  std::vector<double> avg_reward;       // average reward per step of the evaluation
  std::vector<double> avg_q;            // average Q(s, pi(s)) of the evaluation
  std::size_t size() const { return iteration.size(); }
};

// Reads metrics.csv: a header naming at least iteration, avg_reward and avg_q, then one row
// per evaluation. Blank lines are skipped. Error naming the file and the 1-based line for a
// missing column, a row with the wrong number of fields, a value that is not a number (or not
// an integer iteration), NaN/inf in a column it reads, or iterations that do not increase.
// Except on the last line if it has no newline (a run writing it now): that line is left out,
// with a note in `notes` (if given).
Curve read_metrics(const std::filesystem::path& csv, std::vector<std::string>* notes = nullptr);

enum class Architecture { Consolidated, Separate, Reference };

// "C-DACN-TD" -> Consolidated, rule "TD"; "DACN-G" -> Separate, "G"; anything else
// (DDPG, TD3) -> Reference with an empty rule.
struct VariantName {
  Architecture architecture = Architecture::Reference;
  std::string rule;
  bool summed = false;  // "-summed": the shared torso under one Adam on the summed gradient
};
VariantName parse_variant_name(const std::string& name);
std::string architecture_name(Architecture a);  // "consolidated", "separate", "reference"

struct SeedRun {
  std::string seed;  // the directory name, "seed0"
  int seed_number = 0;
  std::filesystem::path dir;
  Curve curve;  // at least one row
};

struct Variant {
  std::string group, name;
  VariantName kind;
  std::vector<SeedRun> runs;  // ordered by seed number; at least one
};

struct Grid {
  std::filesystem::path dir;
  std::vector<Variant> variants;  // ordered by group, then display_order
  // What was left out and why (a run without rows, a directory that is not a run, ...),
  // one line each, for stderr.
  std::vector<std::string> notes;
};

// Scans GRID. `exclude` (e.g. the report's own output folder inside GRID) is skipped; so are
// hidden entries and plain files. Error for a missing or unreadable GRID, a grid with no run
// that has rows, and every malformed metrics.csv (read_metrics).
Grid scan_grid(const std::filesystem::path& dir, const std::filesystem::path& exclude = {});

// Sort key within a group: consolidated S, TD, G, H (other rules after, by name), then the
// same for separate, then references by name.
bool display_before(const Variant& a, const Variant& b);

}  // namespace cdacn::report
