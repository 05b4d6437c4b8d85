#include "env/frame_stack.hpp"

#include <algorithm>

#include "core/error.hpp"

namespace cdacn::env {

FrameStack::FrameStack(Env& env, int frames)
    : env_(env), k_(frames), buf_(static_cast<std::size_t>(std::max(frames, 1)) * kPixelCount) {
  if (frames < 1 || frames > 64)
    throw Error("frame stack: frames must be in [1, 64], got " + std::to_string(frames));
}

void FrameStack::reset(std::uint64_t seed) {
  env_.reset(seed);
  refill();
}

void FrameStack::reset() {
  env_.reset();
  refill();
}

void FrameStack::refill() {
  head_ = 0;
  env_.render_gray(slot(0));
  for (int i = 1; i < k_; ++i) std::copy_n(buf_.data(), kPixelCount, slot(i).data());
}

StepResult FrameStack::step(std::span<const double> action) {
  const StepResult r = env_.step(action);
  head_ = (head_ + 1) % k_;
  env_.render_gray(slot(head_));
  return r;
}

void FrameStack::observe(std::span<std::uint8_t> out) const {
  if (out.size() != size())
    throw Error("frame stack: output buffer has " + std::to_string(out.size()) +
                " bytes, expected " + std::to_string(size()));
  for (int i = 0; i < k_; ++i) {
    const int s = (head_ + 1 + i) % k_;  // oldest first
    std::copy_n(buf_.data() + static_cast<std::size_t>(s) * kPixelCount, kPixelCount,
                out.data() + static_cast<std::size_t>(i) * kPixelCount);
  }
}

std::span<const std::uint8_t> FrameStack::latest() const {
  return {buf_.data() + static_cast<std::size_t>(head_) * kPixelCount, kPixelCount};
}

}  // namespace cdacn::env
