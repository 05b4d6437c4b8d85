#pragma once
// What the Python module steps (docs/python.md): one environment with the observation the agent
// sees (its state vector, or a stack of 84x84 frames as in thesis Figure 5), the call-order
// rules of Gymnasium's API (reset before step, no step after the episode ended, nothing after
// close), and seeding as Gymnasium does it. No pybind11 here: envs_module.cpp converts.
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/params.hpp"
#include "env/env.hpp"
#include "env/frame_stack.hpp"
#include "render/image.hpp"

namespace cdacn::python {

// A call made in the wrong order (step before reset, step after the episode ended, any call
// after close): Python's RuntimeError. Every cdacn::Error (bad values) is a ValueError.
class CallOrderError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Stacked frames an observation may hold (the trainer's agent.frames range).
inline constexpr int kMaxFrames = 16;

// A fresh 64-bit seed from the operating system, for the first reset() without a seed
// (Gymnasium draws its first seed from OS entropy too).
std::uint64_t entropy_seed();

class NativeEnv {
 public:
  // Error for an unknown name or setting, a bad value, or frames outside [1, kMaxFrames].
  NativeEnv(const std::string& name, bool pixels, int frames, const Overrides& settings);

  const env::EnvSpec& spec() const { return env_->spec(); }
  bool pixels() const { return stack_ != nullptr; }
  int frames() const { return stack_ ? stack_->frames() : 0; }
  // Elements of one observation: frames * 84 * 84 bytes, or the state's floats.
  std::size_t observation_size() const;

  // Starts an episode. With a seed the RNG is reseeded; without one it continues its stream,
  // except at the very first reset, which draws a seed from entropy_seed().
  void reset(std::optional<std::uint64_t> seed);
  // CallOrderError before the first reset, after the episode ended, or after close();
  // Error (from the environment) for a wrong length or a non-finite action.
  env::StepResult step(std::span<const double> action);
  bool episode_over() const { return env_->episode_over(); }
  std::int64_t elapsed_steps() const { return env_->elapsed_steps(); }

  // The current observation into `out` (observation_size() elements of the right type).
  void observe(std::span<float> out) const;
  void observe(std::span<std::uint8_t> out) const;

  std::vector<double> physical_state() const;
  // Sets the exact physical state (after a reset); the frame stack is refilled with its frame.
  void set_physical_state(std::span<const double> state);
  render::RgbImage render_rgb() const;

  void close() { closed_ = true; }
  bool closed() const { return closed_; }

 private:
  void require_open(const char* call) const;
  void require_started(const char* call) const;
  std::unique_ptr<env::Env> env_;
  std::unique_ptr<env::FrameStack> stack_;
  bool seeded_ = false, started_ = false, closed_ = false;
  bool state_set_by_hand_ = false;  // since the last reset
};

}  // namespace cdacn::python
