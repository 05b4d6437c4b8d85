#include "cli/video.hpp"

#include <vector>

namespace cdacn::cli {

EpisodeSummary record_episode(env::Env& env, const Policy& policy, std::uint64_t seed,
                              std::int64_t max_steps, View view, render::GifWriter& gif) {
  EpisodeSummary s;
  env.reset(seed);
  s.last_frame = render_view(env, view);
  gif.add_frame(s.last_frame);
  std::vector<double> action(static_cast<std::size_t>(env.spec().action_dim));
  while (s.steps < max_steps) {
    policy(env, action);
    const env::StepResult r = env.step(action);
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

}  // namespace cdacn::cli
