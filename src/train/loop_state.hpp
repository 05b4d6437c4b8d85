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
  std::int64_t iteration = 0;    // the next iteration to run
  std::int64_t episodes = 0;     // training episodes finished
  std::int64_t evaluations = 0;  // evaluations after iteration 0 (each has its own seed)
  double episode_return = 0;     // of the current training episode so far
  std::int64_t episode_length = 0;
  RowAccumulator since_last_row;
  // The current episode: the environment's RNG state before its reset and every action since.
  // Replaying them rebuilds the environment and its frame stack exactly.
  Rng::State episode_rng{};
  std::vector<std::vector<double>> episode_actions;
  // The evaluation at `iteration` was stopped part-way (a SIGTERM during it): the resume runs
  // it before the next iteration. Its row and `evaluations` count only once it finishes.
  bool evaluation_pending = false;
};

// A checkpoint's progress.json: the loop state and the RNGs and counters of the other parts.
struct Progress {
  std::string config;  // the run's config.toml text
  LoopState loop;
  Rng::State agent_rng{};  // exploration coins and replay sampling
  Rng::State noise_rng{};  // the learner's target-smoothing noise
  std::vector<double> ou_state;
  std::int64_t learner_updates = 0;
  double wall_seconds = 0;
  std::uint64_t demonstrations_fingerprint = 0;
  // The learner backend the run trained with ("libtorch", "fused"): a resume of a run.learner =
  // auto run keeps it whatever this CPU would pick. Empty in checkpoints from before it.
  std::string learner;
  std::vector<std::pair<std::string, std::uintmax_t>> log_sizes;  // RunLog::sizes()
  // The SHA-256 of each log's first log_sizes bytes (RunLog::prefix_sha256): a digit changed
  // inside them is refused on resume. Empty in checkpoints from before it (line counts only).
  std::vector<std::pair<std::string, std::string>> log_sha256;
};

std::string progress_to_json(const Progress& p);  // one line

// What the run's configuration allows a progress.json to hold.
struct ProgressBounds {
  std::int64_t iterations = 0;  // run.iterations
  std::int64_t eval_every = 1;  // run.eval_every
  std::int64_t action_dim = 1;
  std::int64_t max_episode_steps = 0;  // 0: no time limit
};

// Checks every field of a parsed progress.json against the run (a checksum proves the file is
// the one written; this proves the one written makes sense): the iteration inside the run, the
// counters consistent with each other (episodes and updates at most the iterations, one
// evaluation per eval_every), the current episode's actions of the env's size, finite and in
// [-1, 1], RNG states that xoshiro can run from, and exactly the run's three logs in "files".
// Error "checkpoint <name> is inconsistent: <field> ..." for the first field that is not.
void check_progress(const Progress& p, const ProgressBounds& bounds, const std::string& name);
// Error "checkpoint <name> is corrupt" (not JSON) or "... is malformed: ..." (a key missing or
// of the wrong type).
Progress progress_from_json(const std::string& text, const std::string& name);

}  // namespace cdacn::train
