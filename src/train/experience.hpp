#pragma once
// Steps 2 and 3 of Algorithm 2 (thesis section VII): the transitions the agent stores and the
// minibatches it samples. Replay memory (docs/replay.md) holds the agent's own transitions,
// prefilled with a teacher's demonstrations when the run has them; with agent.demo_fraction > 0
// a second memory holds only the demonstrations and supplies that share of every minibatch
// (docs/teachers.md). T is the stored frame: std::uint8_t (pixels) or float (state).
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "agent/learner.hpp"
#include "agent/replay_memory.hpp"
#include "core/rng.hpp"
#include "teach/demonstrations.hpp"
#include "train/observer.hpp"
#include "train/train_config.hpp"

namespace cdacn::train {

template <class T>
std::span<const T> latest_frame(const Observer& o) {
  if constexpr (std::is_same_v<T, std::uint8_t>)
    return o.latest_pixels();
  else
    return o.latest_state();
}

template <class T>
class Experience {
 public:
  // `demos` (may be null) must outlive this object; `obs` gives the frame and stack sizes.
  Experience(const TrainConfig& cfg, const Observer& obs, std::int64_t action_dim,
             const teach::Demonstrations* demos);

  // A fresh run's replay: the demonstrations first, then the training episode's first frame.
  void start(std::span<const T> first_frame);
  void begin_episode(std::span<const T> first_frame) { replay_.begin_episode(first_frame); }
  void store(std::span<const double> action, const env::StepResult& r, std::span<const T> frame);

  bool ready() const { return replay_.size() >= cfg_.replay.warmup; }  // the warm-up is in
  // b transitions as the learner's tensors (viewing this object's buffers until the next call).
  agent::TrainBatch sample(Rng& rng);

  agent::ReplayMemory<T>& replay() { return replay_; }  // for checkpoints

 private:
  // Replays every demonstration episode in an environment of its own (the training env's state
  // and RNG stay untouched) into `memory` as ordinary transitions.
  void add_demonstrations(agent::ReplayMemory<T>& memory) const;

  const TrainConfig& cfg_;
  const teach::Demonstrations* demos_;
  std::int64_t stack_, obs_dim_, action_dim_;
  agent::ReplayMemory<T> replay_;
  std::unique_ptr<agent::ReplayMemory<T>> demo_replay_;
  std::int64_t demo_samples_ = 0;  // of each minibatch
  typename agent::ReplayMemory<T>::Batch batch_, demo_batch_;
  std::vector<float> action_f_;
};

extern template class Experience<std::uint8_t>;
extern template class Experience<float>;

}  // namespace cdacn::train
