#include "env/env.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "core/params.hpp"

namespace cdacn::env {

bool Box::contains(std::span<const float> x) const {
  if (x.size() != low.size()) return false;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (!std::isfinite(x[i]) || x[i] < low[i] || x[i] > high[i]) return false;
  return true;
}

void Env::reset(std::uint64_t seed) {
  rng_.reseed(seed);
  reset();
}

void Env::reset() {
  elapsed_ = 0;
  started_ = true;
  over_ = false;
  reset_impl();
}

StepResult Env::step(std::span<const double> action) {
  if (!started_) throw Error(spec_.name + ": step() called before reset()");
  if (over_) throw Error(spec_.name + ": step() called after the episode ended; call reset()");
  const auto n = static_cast<std::size_t>(spec_.action_dim);
  if (action.size() != n)
    throw Error(spec_.name + ": action needs " + std::to_string(n) + " value(s), got " +
                std::to_string(action.size()));
  double clipped[8];
  std::vector<double> heap;  // only for N > 8, which no thesis environment has
  double* a = clipped;
  if (n > 8) {
    heap.resize(n);
    a = heap.data();
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(action[i]))
      throw Error(spec_.name + ": action[" + std::to_string(i) + "] is not finite");
    a[i] = std::clamp(action[i], -1.0, 1.0);
  }
  const Outcome o = step_impl({a, n});
  ++elapsed_;
  StepResult r{o.reward, o.terminated, false};
  r.truncated = !o.terminated && spec_.max_episode_steps > 0 && elapsed_ >= spec_.max_episode_steps;
  over_ = r.done();
  return r;
}

void Env::set_physical_state(std::span<const double> state) {
  if (!accepts_state_length(state.size())) {
    std::string names;
    for (const auto& s : spec_.physical_state_names) names += (names.empty() ? "" : ",") + s;
    throw Error(spec_.name + ": physical state has " + std::to_string(state.size()) +
                " values, expected " + std::to_string(spec_.physical_state_names.size()) + " (" +
                names + ")");
  }
  for (std::size_t i = 0; i < state.size(); ++i)
    if (!std::isfinite(state[i]))
      throw Error(spec_.name + ": physical state value " + std::to_string(i) + " is not finite");
  set_physical_state_impl(state);
  started_ = true;
  over_ = false;
}

void require_finite_step(const Env& env, const StepResult& r, const std::string& where) {
  const std::vector<double> state = env.physical_state();
  const auto& names = env.spec().physical_state_names;
  std::string values;
  const auto add = [&](const std::string& name, double v) {
    values += (values.empty() ? "" : ", ") + name + " = " + format_real(v);
  };
  for (std::size_t i = 0; i < state.size(); ++i)
    if (!std::isfinite(state[i]))
      add(i < names.size() ? names[i] : "state value " + std::to_string(i + 1), state[i]);
  const bool bad_state = !values.empty(), bad_reward = !std::isfinite(r.reward);
  if (bad_reward) add("reward", r.reward);
  if (!bad_state && !bad_reward) return;
  const std::string what = bad_state && bad_reward ? "the state and the reward"
                           : bad_state             ? "the state"
                                                   : "the reward";
  throw Error(where + ": " + what + " became non-finite (" + values +
              "): the environment's arithmetic overflowed");
}

}  // namespace cdacn::env
