#pragma once
// A replay minibatch as the learner's tensors, without copying: the tensors view the batch's
// buffers (valid until the next sample() into it).
#include <cstdint>
#include <type_traits>
#include <vector>

#include <torch/torch.h>

#include "agent/learner.hpp"
#include "agent/replay_memory.hpp"
#include "env/env.hpp"

namespace cdacn::train {

// obs/next_obs are uint8 [B, frames, 84, 84] (pixels) or float [B, obs_dim] (state).
template <class T>
agent::TrainBatch as_tensors(typename agent::ReplayMemory<T>::Batch& b, bool pixels,
                             std::int64_t frames, std::int64_t obs_dim, std::int64_t action_dim) {
  const std::int64_t n = b.size;
  const auto dtype = std::is_same_v<T, std::uint8_t> ? torch::kUInt8 : torch::kFloat32;
  const std::vector<std::int64_t> shape =
      pixels ? std::vector<std::int64_t>{n, frames, env::kPixelSize, env::kPixelSize}
             : std::vector<std::int64_t>{n, obs_dim};
  agent::TrainBatch t;
  t.obs = torch::from_blob(b.obs.data(), shape, dtype);
  t.next_obs = torch::from_blob(b.next_obs.data(), shape, dtype);
  t.action = torch::from_blob(b.action.data(), {n, action_dim}, torch::kFloat32);
  t.reward = torch::from_blob(b.reward.data(), {n, 1}, torch::kFloat32);
  t.terminated = torch::from_blob(b.terminated.data(), {n, 1}, torch::kFloat32);
  return t;
}

}  // namespace cdacn::train
