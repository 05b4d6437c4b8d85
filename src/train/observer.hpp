#pragma once
// The agent's view of an environment: either its low-dimensional state vector or a stack of
// 84x84 grayscale frames (thesis Figure 4), as a [1, ...] tensor for acting, plus the latest
// frame (the unit replay memory stores).
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <torch/torch.h>

#include "env/env.hpp"
#include "env/frame_stack.hpp"

namespace cdacn::train {

class Observer {
 public:
  Observer(env::Env& env, bool pixels, int frames);

  void reset(std::uint64_t seed);
  void reset();
  env::StepResult step(std::span<const double> action);

  // The current observation, batch of one: uint8 [1, k, 84, 84] or float [1, D]. The tensor
  // views this object's buffer: valid until the next step or reset.
  torch::Tensor tensor();
  // The newest frame: 84*84 bytes (pixels) or the D floats of the state (state).
  std::span<const std::uint8_t> latest_pixels() const { return stack_->latest(); }
  std::span<const float> latest_state() const { return state_; }

  bool pixels() const { return pixels_; }
  // Elements of one replay frame (84*84 or D) and of one stacked observation.
  std::int64_t frame_size() const;
  std::int64_t obs_dim() const { return static_cast<std::int64_t>(state_.size()); }
  env::Env& env() { return env_; }

 private:
  void refresh();
  env::Env& env_;
  bool pixels_;
  std::unique_ptr<env::FrameStack> stack_;
  std::vector<std::uint8_t> stacked_;
  std::vector<float> state_;
};

}  // namespace cdacn::train
