#include "train/evaluation.hpp"

#include <cmath>
#include <limits>

namespace cdacn::train {

std::vector<double> to_doubles(const torch::Tensor& a) {
  const auto c = a.contiguous().to(torch::kFloat64);
  return {c.data_ptr<double>(), c.data_ptr<double>() + c.numel()};
}

std::uint64_t evaluation_seed(std::int64_t run_seed, std::int64_t evaluations_before) {
  return static_cast<std::uint64_t>(run_seed) + 1'000'000 +
         static_cast<std::uint64_t>(evaluations_before);
}

void ActionStats::add(const std::vector<double>& action) {
  for (double a : action) {
    sum_abs += std::abs(a);
    if (std::abs(a) >= kSaturatedAction) ++saturated;
  }
  components += static_cast<std::int64_t>(action.size());
}

double ActionStats::mean_abs() const {
  return components > 0 ? sum_abs / static_cast<double>(components) : 0.0;
}

double ActionStats::saturated_fraction() const {
  return components > 0 ? static_cast<double>(saturated) / static_cast<double>(components) : 0.0;
}

EvalResult evaluate(agent::Learner& learner, Observer& o, std::int64_t steps, std::uint64_t seed) {
  return *evaluate(learner, o, steps, seed, {});
}

std::optional<EvalResult> evaluate(agent::Learner& learner, Observer& o, std::int64_t steps,
                                   std::uint64_t seed, const std::function<bool()>& interrupted,
                                   const std::function<void(const EvalStep&)>& on_step) {
  o.reset(seed);
  EvalResult e;
  double reward = 0, q = 0, episode_return = 0, returns = 0;
  std::vector<double> action;
  ActionStats actions;
  for (std::int64_t i = 0; i < steps; ++i) {
    if (interrupted && i % kInterruptCheckSteps == 0 && i > 0 && interrupted()) return std::nullopt;
    const auto out = learner.act_and_value(o.tensor());
    const double q_here = out.q.item<double>();
    q += q_here;
    action = to_doubles(out.action);
    actions.add(action);
    const auto r = o.step(action);
    reward += r.reward;
    episode_return += r.reward;
    if (on_step) on_step({i, e.episodes, q_here, action, r.reward, r.done()});
    if (r.done()) {
      ++e.episodes;
      returns += episode_return;
      episode_return = 0;
      o.reset();
    }
  }
  e.avg_reward = reward / static_cast<double>(steps);
  e.avg_q = q / static_cast<double>(steps);
  e.mean_abs_action = actions.mean_abs();
  e.saturated_fraction = actions.saturated_fraction();
  e.avg_return = e.episodes > 0 ? returns / static_cast<double>(e.episodes)
                                : std::numeric_limits<double>::quiet_NaN();
  return e;
}

}  // namespace cdacn::train
