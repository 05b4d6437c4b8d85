#include "train/experience.hpp"

#include <algorithm>
#include <cmath>

#include "env/registry.hpp"
#include "train/batch_tensors.hpp"

namespace cdacn::train {

template <class T>
Experience<T>::Experience(const TrainConfig& cfg, const Observer& obs, std::int64_t action_dim,
                          const teach::Demonstrations* demos)
    : cfg_(cfg),
      demos_(demos),
      stack_(cfg.pixels() ? cfg.net.frames : 1),
      obs_dim_(obs.obs_dim()),
      action_dim_(action_dim),
      replay_(cfg.replay.capacity, obs.frame_size(), stack_, action_dim),
      action_f_(static_cast<std::size_t>(action_dim)) {
  if (demos_ && cfg_.replay.demo_fraction > 0) {
    demo_replay_ = std::make_unique<agent::ReplayMemory<T>>(teach::total_steps(*demos_) + 1,
                                                            obs.frame_size(), stack_, action_dim);
    add_demonstrations(*demo_replay_);
    // At least one transition of every minibatch is the agent's own.
    demo_samples_ =
        std::min<std::int64_t>(std::llround(cfg_.replay.demo_fraction * cfg_.replay.batch_size),
                               cfg_.replay.batch_size - 1);
  }
}

template <class T>
void Experience<T>::start(std::span<const T> first_frame) {
  if (demos_) add_demonstrations(replay_);
  replay_.begin_episode(first_frame);
}

template <class T>
void Experience<T>::store(std::span<const double> action, const env::StepResult& r,
                          std::span<const T> frame) {
  for (std::size_t i = 0; i < action_f_.size(); ++i) action_f_[i] = static_cast<float>(action[i]);
  replay_.add(action_f_, static_cast<float>(r.reward), r.terminated, r.truncated, frame);
}

template <class T>
agent::TrainBatch Experience<T>::sample(Rng& rng) {
  replay_.sample(rng, cfg_.replay.batch_size - demo_samples_, batch_);
  if (demo_samples_ > 0) {
    demo_replay_->sample(rng, demo_samples_, demo_batch_);
    batch_.append(demo_batch_);
  }
  return as_tensors<T>(batch_, cfg_.pixels(), stack_, obs_dim_, action_dim_);
}

template <class T>
void Experience<T>::add_demonstrations(agent::ReplayMemory<T>& memory) const {
  const auto demo_env = env::make_env(cfg_.run.env, cfg_.env_settings);
  Observer o(*demo_env, cfg_.pixels(), static_cast<int>(cfg_.net.frames));
  std::vector<float> action_f(action_f_.size());
  for (const auto& ep : demos_->episodes) {
    std::size_t i = 0;
    teach::replay_episode(
        [&](std::uint64_t seed) {
          o.reset(seed);
          memory.begin_episode(latest_frame<T>(o));
        },
        [&](std::span<const double> a) { return o.step(a); }, ep,
        [&](const env::StepResult& r) {
          const auto& a = ep.actions[i++];
          for (std::size_t k = 0; k < a.size(); ++k) action_f[k] = static_cast<float>(a[k]);
          memory.add(action_f, static_cast<float>(r.reward), r.terminated, r.truncated,
                     latest_frame<T>(o));
        });
  }
}

template class Experience<std::uint8_t>;
template class Experience<float>;

}  // namespace cdacn::train
