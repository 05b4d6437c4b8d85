#pragma once
// One metrics.csv row as the trainer fills it (docs/training.md, "Output directory"). Kept apart
// from run_log.hpp, which needs LibTorch, so the column table (metrics_columns.hpp) and its
// readers (the report, the Python module's envs side) can live in cdacn_core.
#include <cstdint>

namespace cdacn::train {

struct EvalResult {
  double avg_reward = 0;      // per step
  double avg_q = 0;           // Q(s, pi(s)) over the visited states
  std::int64_t episodes = 0;  // episodes finished during the evaluation
  double avg_return = 0;      // mean return of those episodes (NaN if none finished)
  // The greedy actions' size, to tell a learning actor from one stuck at its tanh bound: the
  // mean |a| over every component of every action, and the share of components at
  // |a| >= kSaturatedAction.
  double mean_abs_action = 0;
  double saturated_fraction = 0;
};

inline constexpr double kSaturatedAction = 0.99;

struct MetricsRow {
  std::int64_t iteration = 0;
  EvalResult eval;
  double epsilon = 0;
  std::int64_t episodes = 0;  // training episodes finished so far
  double train_return = 0;    // mean return of the training episodes since the last row
  double critic_loss = 0, actor_loss = 0, active_fraction = 0;  // means since the last row
  double better_sample_fraction = 0;  // mean since the last row (NaN when nothing measured it)
  std::int64_t updates = 0;
  double wall_seconds = 0;  // timing.csv's column, not metrics.csv's (metrics stay reproducible)
};

}  // namespace cdacn::train
