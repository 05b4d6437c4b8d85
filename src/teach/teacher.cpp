#include "teach/teacher.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace cdacn::teach {

Demonstrations demonstrations_for(const env::Env& env, const std::string& teacher) {
  Demonstrations d;
  d.env = env.spec().name;
  d.env_config = env.spec().config;
  d.teacher = teacher;
  return d;
}

EpisodeRecorder::EpisodeRecorder(env::Env& env, std::int64_t max_steps)
    : env_(env), max_steps_(max_steps) {
  if (max_steps < 1) throw Error("an episode needs at least one step");
}

void EpisodeRecorder::begin(std::uint64_t seed) {
  env_.reset(seed);
  current_ = DemoEpisode{};
  current_.seed = seed;
  running_ = true;
  last_ = {};
}

env::StepResult EpisodeRecorder::step(std::span<const double> action) {
  if (!running_) throw Error("no episode is running (call begin first)");
  std::vector<double> a(action.begin(), action.end());
  for (double& x : a)
    if (std::isfinite(x)) x = std::clamp(x, -1.0, 1.0);  // non-finite: env.step's Error
  const env::StepResult r = env_.step(a);
  current_.actions.push_back(std::move(a));
  current_.total_reward += r.reward;
  last_ = r;
  if (r.done() || static_cast<std::int64_t>(current_.actions.size()) >= max_steps_)
    running_ = false;
  return r;
}

DemoEpisode run_controller_episode(env::Env& env, const env::Controller& controller,
                                   std::uint64_t seed, std::int64_t max_steps,
                                   env::StepResult* last) {
  EpisodeRecorder rec(env, max_steps);
  rec.begin(seed);
  std::vector<double> action(static_cast<std::size_t>(env.spec().action_dim));
  while (rec.running()) {
    controller(env, action);
    rec.step(action);
  }
  if (last) *last = rec.last();
  return rec.current();
}

}  // namespace cdacn::teach
