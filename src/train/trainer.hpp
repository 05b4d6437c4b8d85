#pragma once
// The training loop of Algorithm 2 with the thesis's evaluation protocol (SPEC sections 1
// and 5): act (epsilon-random or pi), step, store, sample, update, copy targets every C, and
// every eval_every iterations run eval_steps greedy steps on a separate environment instance,
// recording the average reward per step and the average Q(s, pi(s)).
#include <cstdint>
#include <functional>
#include <string>

#include "agent/learner.hpp"
#include "train/observer.hpp"
#include "train/train_config.hpp"

namespace cdacn::train {

struct EvalResult {
  double avg_reward = 0;  // per step
  double avg_q = 0;       // Q(s, pi(s)) over the visited states
  std::int64_t episodes = 0;  // episodes finished during the evaluation
};

// Runs `steps` greedy steps (no exploration, no learning) from reset(seed), resetting at
// episode ends.
EvalResult evaluate(agent::Learner& learner, Observer& observer, std::int64_t steps,
                    std::uint64_t seed);

struct MetricsRow {
  std::int64_t iteration = 0;
  EvalResult eval;
  double epsilon = 0;
  std::int64_t episodes = 0;        // training episodes finished so far
  double train_return = 0;          // mean return of the training episodes since the last row
  double critic_loss = 0, actor_loss = 0, active_fraction = 0;  // means since the last row
  std::int64_t updates = 0;
  double wall_seconds = 0;
};

struct TrainHooks {
  std::function<void(const MetricsRow&)> on_eval;
  // Called every few hundred iterations with (iteration, seconds since start).
  std::function<void(std::int64_t, double, double epsilon, const MetricsRow* last)> on_progress;
};

// Trains per `config`, writing into `out_dir` (must not exist or be empty: Error otherwise):
// config.toml (resolved), metrics.csv (one row per evaluation), episodes.csv (one row per
// training episode) and model.pt (the online networks) at the end.
void train(const TrainConfig& config, const std::string& out_dir, const TrainHooks& hooks = {});

// Loads a finished run's config.toml and model.pt into a learner (for `cdacn eval`).
struct LoadedRun {
  TrainConfig config;
  std::unique_ptr<agent::Learner> learner;
};
LoadedRun load_run(const std::string& run_dir);

// Creates `dir` (and parents); Error if it exists and is not empty, so no earlier result is
// ever overwritten.
void prepare_output_dir(const std::string& dir);

extern const char* const kMetricsHeader;

}  // namespace cdacn::train
