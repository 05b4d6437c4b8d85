#pragma once
// What Algorithm 2 carries from one iteration to the next besides the networks, the optimisers
// and replay memory, and its form in a checkpoint's progress.json (docs/training.md,
// "Checkpoints and resume"). Restoring it, with state.pt and replay.bin, continues a run so
// that its logs are byte for byte those of a run straight through.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/rng.hpp"
#include "train/run_log.hpp"

namespace cdacn::train {

struct LoopState {
  std::int64_t iteration = 0;       // the next iteration to run
  std::int64_t episodes = 0;        // training episodes finished
  std::int64_t evaluations = 0;     // evaluations after iteration 0 (each has its own seed)
  double episode_return = 0;        // of the current training episode so far
  std::int64_t episode_length = 0;
  RowAccumulator since_last_row;
  // The current episode: the environment's RNG state before its reset and every action since.
  // Replaying them rebuilds the environment and its frame stack exactly.
  Rng::State episode_rng{};
  std::vector<std::vector<double>> episode_actions;
};

// A checkpoint's progress.json: the loop state and the RNGs and counters of the other parts.
struct Progress {
  std::string config;  // the run's config.toml text
  LoopState loop;
  Rng::State agent_rng{};      // exploration coins and replay sampling
  Rng::State noise_rng{};      // the learner's target-smoothing noise
  std::vector<double> ou_state;
  std::int64_t learner_updates = 0;
  double wall_seconds = 0;
  std::uint64_t demonstrations_fingerprint = 0;
  std::vector<std::pair<std::string, std::uintmax_t>> log_sizes;  // RunLog::sizes()
};

std::string progress_to_json(const Progress& p);  // one line
// Error "checkpoint <name> is corrupt" (not JSON) or "... is malformed: ..." (a key missing or
// of the wrong type).
Progress progress_from_json(const std::string& text, const std::string& name);

}  // namespace cdacn::train
