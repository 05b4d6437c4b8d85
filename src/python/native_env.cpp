#include "python/native_env.hpp"

#include <random>

#include "core/error.hpp"
#include "env/registry.hpp"

namespace cdacn::python {

std::uint64_t entropy_seed() {
  std::random_device device;
  return (static_cast<std::uint64_t>(device()) << 32) ^ device();
}

NativeEnv::NativeEnv(const std::string& name, bool pixels, int frames, const Overrides& settings)
    : env_(env::make_env(name, settings)) {
  if (frames < 1 || frames > kMaxFrames)
    throw Error("frames must be in [1, " + std::to_string(kMaxFrames) + "] (got " +
                std::to_string(frames) + ")");
  if (pixels) stack_ = std::make_unique<env::FrameStack>(*env_, frames);
}

std::size_t NativeEnv::observation_size() const {
  return stack_ ? stack_->size() : env_->spec().observation.size();
}

void NativeEnv::require_open(const char* call) const {
  if (closed_) throw CallOrderError(std::string(call) + " after close()");
}

void NativeEnv::require_started(const char* call) const {
  require_open(call);
  if (!started_) throw CallOrderError(std::string(call) + " before reset()");
}

void NativeEnv::reset(std::optional<std::uint64_t> seed) {
  require_open("reset()");
  if (!seed && !seeded_) seed = entropy_seed();
  if (seed) {
    if (stack_)
      stack_->reset(*seed);
    else
      env_->reset(*seed);
    seeded_ = true;
  } else if (stack_) {
    stack_->reset();
  } else {
    env_->reset();
  }
  started_ = true;
  state_set_by_hand_ = false;
}

env::StepResult NativeEnv::step(std::span<const double> action) {
  require_started("step()");
  if (env_->episode_over())
    throw CallOrderError("step() after the episode ended (terminated or truncated): call reset()");
  const env::StepResult r = stack_ ? stack_->step(action) : env_->step(action);
  // Only a state set by hand (reset(options={"state": ...})) can overflow the physics; the
  // check (which copies the state) is skipped otherwise, for the vector env's sake.
  if (state_set_by_hand_) env::require_finite_step(*env_, r, "step()");
  return r;
}

void NativeEnv::observe(std::span<float> out) const {
  require_started("observe()");
  env_->observe(out);
}

void NativeEnv::observe(std::span<std::uint8_t> out) const {
  require_started("observe()");
  if (!stack_) throw Error("observe(): this environment observes its state, not pixels");
  stack_->observe(out);
}

std::vector<double> NativeEnv::physical_state() const {
  require_started("physical_state()");
  return env_->physical_state();
}

void NativeEnv::set_physical_state(std::span<const double> state) {
  require_started("set_physical_state()");
  env_->set_physical_state(state);
  state_set_by_hand_ = true;
  if (stack_) stack_->refill();
}

render::RgbImage NativeEnv::render_rgb() const {
  require_started("render()");
  return env_->render_rgb();
}

}  // namespace cdacn::python
