#include "env/env_checker.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace cdacn::env {

namespace {

void fail(const Env& env, std::int64_t step, const std::string& what) {
  throw Error("env check failed for " + env.spec().name + " at step " + std::to_string(step) +
              ": " + what);
}

void check_observation(const Env& env, std::vector<float>& obs, std::int64_t step) {
  env.observe(obs);
  const Box& box = env.spec().observation;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const std::string name =
        i < env.spec().observation_names.size() ? env.spec().observation_names[i] : "";
    if (!std::isfinite(obs[i])) fail(env, step, "observation " + name + " is not finite");
    if (obs[i] < box.low[i] || obs[i] > box.high[i])
      fail(env, step,
           "observation " + name + " = " + std::to_string(obs[i]) + " outside [" +
               std::to_string(box.low[i]) + ", " + std::to_string(box.high[i]) + "]");
  }
  for (double v : env.physical_state())
    if (!std::isfinite(v)) fail(env, step, "physical state is not finite");
}

}  // namespace

CheckReport check_env(Env& env, const CheckOptions& opt) {
  const EnvSpec& spec = env.spec();
  if (spec.observation.low.size() != spec.observation.high.size())
    fail(env, 0, "observation bounds have different lengths");
  if (spec.observation_names.size() != spec.observation.size())
    fail(env, 0, "observation_names does not match the observation size");
  if (spec.action_dim < 1) fail(env, 0, "action_dim < 1");

  std::vector<float> obs(spec.observation.size()), first(obs.size()), again(obs.size());
  std::vector<std::uint8_t> frame(kPixelCount), frame_again(kPixelCount);

  // reset(seed) is reproducible, observation and pixels alike.
  env.reset(opt.seed);
  env.observe(first);
  env.render_gray(frame);
  const auto state0 = env.physical_state();
  env.reset(opt.seed);
  env.observe(again);
  env.render_gray(frame_again);
  if (first != again || frame != frame_again || env.physical_state() != state0)
    fail(env, 0, "reset(seed) twice with the same seed gave different initial states");

  const auto rgb = env.render_rgb();
  if (rgb.width != spec.rgb_width || rgb.height != spec.rgb_height ||
      rgb.data.size() != static_cast<std::size_t>(rgb.width) * rgb.height * 3)
    fail(env, 0, "render_rgb size does not match the spec");

  Rng rng(opt.seed ^ 0x5eedc0ffeeULL);
  std::vector<double> action(spec.action_dim);
  CheckReport report;
  report.min_reward = std::numeric_limits<double>::infinity();
  report.max_reward = -report.min_reward;
  check_observation(env, obs, 0);
  for (std::int64_t t = 1; t <= opt.steps; ++t) {
    // Mostly in range; one step in ten pushes the action past the bounds to exercise clipping.
    const double scale = rng.below(10) == 0 ? 3.0 : 1.0;
    for (auto& a : action) a = rng.uniform(-scale, scale);
    const StepResult r = env.step(action);
    ++report.steps;
    if (!std::isfinite(r.reward)) fail(env, t, "reward is not finite");
    report.min_reward = std::min(report.min_reward, r.reward);
    report.max_reward = std::max(report.max_reward, r.reward);
    if (r.terminated && r.truncated) fail(env, t, "terminated and truncated at once");
    if (r.truncated && spec.max_episode_steps > 0 && env.elapsed_steps() != spec.max_episode_steps)
      fail(env, t, "truncated before the time limit");
    if (!r.done() && spec.max_episode_steps > 0 && env.elapsed_steps() >= spec.max_episode_steps)
      fail(env, t, "time limit reached without truncation");
    check_observation(env, obs, t);
    if (opt.render_every > 0 && t % opt.render_every == 0) env.render_gray(frame);
    if (r.done()) {
      ++report.episodes;
      report.terminations += r.terminated;
      bool refused = false;
      try {
        env.step(action);
      } catch (const Error&) {
        refused = true;
      }
      if (!refused) fail(env, t, "step() after the episode ended was not refused");
      env.reset();
      check_observation(env, obs, t);
    }
  }
  return report;
}

}  // namespace cdacn::env
