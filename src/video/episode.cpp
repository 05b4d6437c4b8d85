#include "video/episode.hpp"

#include <vector>

namespace cdacn::video {

EpisodeSummary record_episode(env::Env& env, const Policy& policy, std::uint64_t seed,
                              std::int64_t max_steps, View view, render::GifWriter& gif) {
  const EpisodeDriver direct{[&env](std::uint64_t s) { env.reset(s); },
                             [&env](std::span<const double> a) { return env.step(a); }};
  return record_episode(env, direct, policy, seed, max_steps, view, gif);
}

EpisodeSummary record_episode(env::Env& env, const EpisodeDriver& driver, const Policy& policy,
                              std::uint64_t seed, std::int64_t max_steps, View view,
                              render::GifWriter& gif) {
  EpisodeSummary s;
  driver.reset(seed);
  s.last_frame = render_view(env, view);
  gif.add_frame(s.last_frame);
  std::vector<double> action(static_cast<std::size_t>(env.spec().action_dim));
  while (s.steps < max_steps) {
    policy(env, action);
    const env::StepResult r = driver.step(action);
    ++s.steps;
    s.total_reward += r.reward;
    s.last_frame = render_view(env, view);
    gif.add_frame(s.last_frame);
    if (r.done()) {
      s.ended = true;
      break;
    }
  }
  return s;
}

}  // namespace cdacn::video
