#pragma once
// One episode, recorded: the frame after reset and one after every step go to a GIF.
#include <cstdint>
#include <functional>
#include <span>

#include "env/env.hpp"
#include "render/image_io.hpp"
#include "video/policy.hpp"
#include "video/view.hpp"

namespace cdacn::video {

struct EpisodeSummary {
  std::int64_t steps = 0;
  double total_reward = 0;
  bool ended = false;           // terminated or truncated before `max_steps` ran out
  render::RgbImage last_frame;  // the frame after the last step
};

// How an episode is driven when the policy needs more than the env (a trained agent on
// pixels steps through its frame stack, so reset and step must go through it). Both must
// reset / step the env that is rendered.
struct EpisodeDriver {
  std::function<void(std::uint64_t seed)> reset;
  std::function<env::StepResult(std::span<const double> action)> step;
};

// Resets `env` with `seed`, then steps `policy` until the episode ends or `max_steps` steps
// have run, adding every frame (1 + steps of them) to `gif`.
EpisodeSummary record_episode(env::Env& env, const Policy& policy, std::uint64_t seed,
                              std::int64_t max_steps, View view, render::GifWriter& gif);
// The same, resetting and stepping through `driver`.
EpisodeSummary record_episode(env::Env& env, const EpisodeDriver& driver, const Policy& policy,
                              std::uint64_t seed, std::int64_t max_steps, View view,
                              render::GifWriter& gif);

}  // namespace cdacn::video
