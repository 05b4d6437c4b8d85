#pragma once
// What the Python module steps (docs/python.md): one environment with the observation the agent
// sees (its state vector, or a stack of 84x84 frames as in thesis Figure 5), the call-order
// rules of Gymnasium's API (reset before step, no step after the episode ended, nothing after
// close), and seeding as Gymnasium does it. No pybind11 here: envs_module.cpp converts.
//
// The time limit and the frame stack are kept here, not by the environment's own counter and
// env::FrameStack, so that the whole state can be copied (snapshot/restore: Python's pickle and
// deepcopy) and the limit can be switched off (Gymnasium's TimeLimit wrapper truncates then).
// Both follow the environment's and FrameStack's rules exactly.
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/params.hpp"
#include "core/rng.hpp"
#include "env/env.hpp"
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

  // The spec of the environment as built from `settings` (its max_episode_steps is the
  // settings' limit, whatever time_limit() was set to since).
  const env::EnvSpec& spec() const { return spec_; }
  const std::string& name() const { return name_; }
  const Overrides& settings() const { return settings_; }
  bool pixels() const { return k_ > 0; }
  int frames() const { return k_; }
  // Elements of one observation: frames * 84 * 84 bytes, or the state's floats.
  std::size_t observation_size() const;

  // Steps after which an episode is truncated; 0: never (Gymnasium's TimeLimit wrapper does
  // it). Starts as spec().max_episode_steps. Error for a negative value.
  std::int64_t time_limit() const { return limit_; }
  void set_time_limit(std::int64_t steps);

  // Starts an episode. With a seed the RNG is reseeded; without one it continues its stream,
  // except at the very first reset, which draws a seed from entropy_seed().
  void reset(std::optional<std::uint64_t> seed);
  // CallOrderError before the first reset, after the episode ended, or after close();
  // Error (from the environment) for a wrong length or a non-finite action.
  env::StepResult step(std::span<const double> action);
  bool episode_over() const { return over_; }
  std::int64_t elapsed_steps() const { return elapsed_; }

  // The current observation into `out` (observation_size() elements of the right type).
  void observe(std::span<float> out) const;
  void observe(std::span<std::uint8_t> out) const;

  std::vector<double> physical_state() const;
  // Sets the exact physical state (after a reset); the frame stack is refilled with its frame.
  // As the environment's set_physical_state: the step counter stays, the episode goes on.
  void set_physical_state(std::span<const double> state);
  render::RgbImage render_rgb() const;

  void close() { closed_ = true; }
  bool closed() const { return closed_; }

  // Everything a copy needs to continue exactly as this one would: the call-order flags, the
  // counter and limit, the RNG's state, the physical state and the stacked frames.
  struct Snapshot {
    bool started = false, seeded = false, closed = false, over = false, state_set_by_hand = false;
    std::int64_t elapsed = 0, time_limit = 0;
    Rng::State rng{};
    std::vector<double> physical_state;
    std::vector<std::uint8_t> frames;  // the stack's slots as stored; empty for state
    int head = 0;                      // slot of the most recent frame
  };
  Snapshot snapshot() const;
  // Into an environment built with the same name, observation, frames and settings: Error if
  // the snapshot does not fit it.
  void restore(const Snapshot& s);

 private:
  void require_open(const char* call) const;
  void require_started(const char* call) const;
  // The environment in exactly `state` with its RNG at `rng`, its own step counter at zero.
  void put_env(std::span<const double> state, const Rng::State& rng);
  std::span<std::uint8_t> slot(int i);
  void refill();
  std::string name_;
  Overrides settings_;
  env::EnvSpec spec_;
  std::unique_ptr<env::Env> env_;  // built with the widest time limit: limit_ decides
  int k_ = 0;                      // stacked frames; 0 for state observations
  int head_ = 0;
  std::vector<std::uint8_t> stack_;  // k_ slots of 84 x 84 (FrameStack's layout)
  std::int64_t limit_ = 0, elapsed_ = 0;
  bool seeded_ = false, started_ = false, closed_ = false, over_ = false;
  bool state_set_by_hand_ = false;  // since the last reset
};

}  // namespace cdacn::python
