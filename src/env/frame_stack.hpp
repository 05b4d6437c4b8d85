#pragma once
// The agent's pixel observation (thesis Figure 5): the last k (= 4) 84x84 grayscale frames.
// At reset every slot holds the first frame (as DQN does), so the stack is never partly empty.
#include <cstdint>
#include <span>
#include <vector>

#include "env/env.hpp"

namespace cdacn::env {

class FrameStack {
 public:
  explicit FrameStack(Env& env, int frames = 4);

  void reset(std::uint64_t seed);
  void reset();
  StepResult step(std::span<const double> action);
  // Re-renders the current frame into every slot (after Env::set_physical_state).
  void refill();

  // frames() x 84 x 84 bytes, oldest frame first.
  void observe(std::span<std::uint8_t> out) const;
  // The most recent frame only.
  std::span<const std::uint8_t> latest() const;

  int frames() const { return k_; }
  std::size_t size() const { return static_cast<std::size_t>(k_) * kPixelCount; }
  Env& env() { return env_; }

 private:
  std::span<std::uint8_t> slot(int i) {
    return {buf_.data() + static_cast<std::size_t>(i) * kPixelCount, kPixelCount};
  }
  Env& env_;
  int k_;
  int head_ = 0;  // slot of the most recent frame
  std::vector<std::uint8_t> buf_;
};

}  // namespace cdacn::env
