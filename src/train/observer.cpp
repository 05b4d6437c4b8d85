#include "train/observer.hpp"

namespace cdacn::train {

Observer::Observer(env::Env& env, bool pixels, int frames)
    : env_(env), pixels_(pixels), state_(env.spec().observation.size()) {
  if (pixels_) {
    stack_ = std::make_unique<env::FrameStack>(env_, frames);
    stacked_.resize(stack_->size());
  }
}

void Observer::refresh() {
  if (pixels_)
    stack_->observe(stacked_);
  else
    env_.observe(state_);
}

void Observer::reset(std::uint64_t seed) {
  if (pixels_)
    stack_->reset(seed);
  else
    env_.reset(seed);
  refresh();
}

void Observer::reset() {
  if (pixels_)
    stack_->reset();
  else
    env_.reset();
  refresh();
}

env::StepResult Observer::step(std::span<const double> action) {
  const auto r = pixels_ ? stack_->step(action) : env_.step(action);
  refresh();
  return r;
}

torch::Tensor Observer::tensor() {
  if (pixels_)
    return torch::from_blob(stacked_.data(),
                            {1, stack_->frames(), env::kPixelSize, env::kPixelSize}, torch::kUInt8);
  return torch::from_blob(state_.data(), {1, obs_dim()}, torch::kFloat32);
}

std::int64_t Observer::frame_size() const { return pixels_ ? env::kPixelCount : obs_dim(); }

}  // namespace cdacn::train
