#pragma once
// The thesis's evaluation protocol (section VIII; docs/training.md): the greedy policy pi(s),
// without exploration or learning, on an environment instance of its own, scored by the
// average reward per step and the critic's average Q(s, pi(s)) over the visited states.
#include <cstdint>
#include <functional>
#include <optional>

#include "agent/learner.hpp"
#include "train/observer.hpp"
#include "train/run_log.hpp"

namespace cdacn::train {

// Sums the greedy actions' components for EvalResult's action columns.
struct ActionStats {
  double sum_abs = 0;
  std::int64_t saturated = 0, components = 0;
  void add(const std::vector<double>& action);
  double mean_abs() const;            // 0 before any action
  double saturated_fraction() const;  // share with |a| >= kSaturatedAction; 0 before any
};

// One greedy step of an evaluation, for a trace of it (`cdacn eval --trace`).
struct EvalStep {
  std::int64_t step = 0;     // 0-based, over the whole evaluation
  std::int64_t episode = 0;  // 0-based; a new one after each episode end
  double q = 0;              // the critic's Q(s, pi(s)) at the step's state
  std::vector<double> action;
  double reward = 0;
  bool done = false;  // the episode ended with this step
};

// Runs `steps` greedy steps from reset(seed), resetting at episode ends.
EvalResult evaluate(agent::Learner& learner, Observer& observer, std::int64_t steps,
                    std::uint64_t seed);
// The same, asking `interrupted` every kInterruptCheckSteps steps: nullopt as soon as it says
// true (a SIGTERM during a long evaluation is answered within a few dozen steps). Nothing the
// run keeps depends on an evaluation that did not finish: the next one starts from reset(seed).
// `on_step`, if given, sees every step as it is taken (the figures do not depend on it).
std::optional<EvalResult> evaluate(agent::Learner& learner, Observer& observer, std::int64_t steps,
                                   std::uint64_t seed, const std::function<bool()>& interrupted,
                                   const std::function<void(const EvalStep&)>& on_step = {});
inline constexpr std::int64_t kInterruptCheckSteps = 64;

// The seed of an evaluation: the k-th evaluation after iteration 0 (k = 0, 1, ...) starts from
// seed + 1e6 + k, and the one at iteration 0 from the same state as the first, so the untrained
// and the first trained policy meet the same start.
std::uint64_t evaluation_seed(std::int64_t run_seed, std::int64_t evaluations_before);

// Copies an action tensor out as doubles (what an environment steps with).
std::vector<double> to_doubles(const torch::Tensor& action);

}  // namespace cdacn::train
