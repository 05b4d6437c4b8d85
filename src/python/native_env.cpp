#include "python/native_env.hpp"

#include <algorithm>
#include <random>

#include "core/error.hpp"
#include "env/registry.hpp"

namespace cdacn::python {

std::uint64_t entropy_seed() {
  std::random_device device;
  return (static_cast<std::uint64_t>(device()) << 32) ^ device();
}

namespace {
// The environment is built with the widest limit its max_episode_steps setting takes, so that
// NativeEnv's own counter decides (NativeEnv::step re-arms it should 10**9 steps pass).
constexpr const char* kLimitKey = "max_episode_steps";
constexpr const char* kWidestLimit = "1000000000";

Overrides without_limit(const Overrides& settings) {
  Overrides out;
  for (const auto& kv : settings)
    if (kv.first != kLimitKey) out.push_back(kv);
  out.emplace_back(kLimitKey, kWidestLimit);
  return out;
}
}  // namespace

NativeEnv::NativeEnv(const std::string& name, bool pixels, int frames, const Overrides& settings)
    : name_(name), settings_(settings), spec_(env::env_spec(name, settings)) {
  if (frames < 1 || frames > kMaxFrames)
    throw Error("frames must be in [1, " + std::to_string(kMaxFrames) + "] (got " +
                std::to_string(frames) + ")");
  env_ = spec_.max_episode_steps > 0 ? env::make_env(name, without_limit(settings))
                                     : env::make_env(name, settings);
  limit_ = spec_.max_episode_steps;
  if (pixels) {
    k_ = frames;
    stack_.assign(static_cast<std::size_t>(k_) * env::kPixelCount, 0);
  }
}

std::size_t NativeEnv::observation_size() const {
  return pixels() ? stack_.size() : spec_.observation.size();
}

void NativeEnv::set_time_limit(std::int64_t steps) {
  if (steps < 0)
    throw Error("the time limit must be 0 (none) or positive (got " + std::to_string(steps) + ")");
  limit_ = steps;
}

void NativeEnv::require_open(const char* call) const {
  if (closed_) throw CallOrderError(std::string(call) + " after close()");
}

void NativeEnv::require_started(const char* call) const {
  require_open(call);
  if (!started_) throw CallOrderError(std::string(call) + " before reset()");
}

std::span<std::uint8_t> NativeEnv::slot(int i) {
  return {stack_.data() + static_cast<std::size_t>(i) * env::kPixelCount, env::kPixelCount};
}

// As env::FrameStack: every slot holds the current frame.
void NativeEnv::refill() {
  if (!pixels()) return;
  head_ = 0;
  env_->render_gray(slot(0));
  for (int i = 1; i < k_; ++i) std::copy_n(stack_.data(), env::kPixelCount, slot(i).data());
}

void NativeEnv::reset(std::optional<std::uint64_t> seed) {
  require_open("reset()");
  if (!seed && !seeded_) seed = entropy_seed();
  if (seed) {
    env_->reset(*seed);
    seeded_ = true;
  } else {
    env_->reset();
  }
  refill();
  elapsed_ = 0;
  started_ = true;
  over_ = false;
  state_set_by_hand_ = false;
}

void NativeEnv::put_env(std::span<const double> state, const Rng::State& rng) {
  env_->reset();  // the environment's own counter and flags start afresh
  env_->set_physical_state(state);
  env_->rng().set_state(rng);
}

env::StepResult NativeEnv::step(std::span<const double> action) {
  require_started("step()");
  if (over_)
    throw CallOrderError("step() after the episode ended (terminated or truncated): call reset()");
  env::StepResult r = env_->step(action);
  ++elapsed_;
  r.truncated = !r.terminated && limit_ > 0 && elapsed_ >= limit_;  // Env::step's rule
  over_ = r.done();
  if (pixels()) {
    head_ = (head_ + 1) % k_;  // as env::FrameStack::step
    env_->render_gray(slot(head_));
  }
  // Only a state set by hand (reset(options={"state": ...})) can overflow the physics; the
  // check (which copies the state) is skipped otherwise, for the vector env's sake.
  if (state_set_by_hand_) env::require_finite_step(*env_, r, "step()");
  // The environment's own limit (10**9 steps) passed: it starts its count again, unchanged.
  if (env_->episode_over() && !r.terminated) put_env(env_->physical_state(), env_->rng().state());
  return r;
}

void NativeEnv::observe(std::span<float> out) const {
  require_started("observe()");
  env_->observe(out);
}

void NativeEnv::observe(std::span<std::uint8_t> out) const {
  require_started("observe()");
  if (!pixels()) throw Error("observe(): this environment observes its state, not pixels");
  if (out.size() != stack_.size())
    throw Error("observe(): the buffer has " + std::to_string(out.size()) + " bytes, expected " +
                std::to_string(stack_.size()));
  for (int i = 0; i < k_; ++i) {
    const int s = (head_ + 1 + i) % k_;  // oldest first
    std::copy_n(stack_.data() + static_cast<std::size_t>(s) * env::kPixelCount, env::kPixelCount,
                out.data() + static_cast<std::size_t>(i) * env::kPixelCount);
  }
}

std::vector<double> NativeEnv::physical_state() const {
  require_started("physical_state()");
  return env_->physical_state();
}

void NativeEnv::set_physical_state(std::span<const double> state) {
  require_started("set_physical_state()");
  env_->set_physical_state(state);
  state_set_by_hand_ = true;
  over_ = false;  // as Env::set_physical_state: the episode can go on from the new state
  refill();
}

render::RgbImage NativeEnv::render_rgb() const {
  require_started("render()");
  return env_->render_rgb();
}

NativeEnv::Snapshot NativeEnv::snapshot() const {
  Snapshot s;
  s.started = started_;
  s.seeded = seeded_;
  s.closed = closed_;
  s.over = over_;
  s.state_set_by_hand = state_set_by_hand_;
  s.elapsed = elapsed_;
  s.time_limit = limit_;
  s.rng = env_->rng().state();
  if (started_) s.physical_state = env_->physical_state();
  s.frames = stack_;
  s.head = head_;
  return s;
}

void NativeEnv::restore(const Snapshot& s) {
  if (s.frames.size() != stack_.size() || s.head < 0 || (k_ > 0 && s.head >= k_))
    throw Error("restore: the snapshot's frames (" + std::to_string(s.frames.size()) +
                " bytes) do not fit this environment's (" + std::to_string(stack_.size()) + ")");
  if (s.elapsed < 0) throw Error("restore: negative step count");
  set_time_limit(s.time_limit);
  if (s.started) put_env(s.physical_state, s.rng);
  env_->rng().set_state(s.rng);
  stack_ = s.frames;
  head_ = s.head;
  elapsed_ = s.elapsed;
  started_ = s.started;
  seeded_ = s.seeded;
  closed_ = s.closed;
  over_ = s.over;
  state_set_by_hand_ = s.state_set_by_hand;
}

}  // namespace cdacn::python
