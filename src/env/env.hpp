#pragma once
// The one interface every environment implements (in the spirit of dm_env / Gymnasium /
// EnvPool): a spec, reset(seed) and step(action), a low-dimensional observation, an 84x84
// grayscale pixel observation, a larger colour frame for people, and exact access to the
// physical state. Each instance owns its RNG; nothing here touches global state.
//
// The base class does the work common to all environments, so each one only writes its
// physics: action validation (dimension, NaN/inf -> Error) and clipping to [-1, 1], the
// time-limit truncation counter, the "step after the episode ended" check, and seeding.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/rng.hpp"
#include "render/image.hpp"

namespace cdacn::env {

// Side of the square grayscale observation (thesis Figure 5: 84x84 frames).
inline constexpr int kPixelSize = 84;
inline constexpr int kPixelCount = kPixelSize * kPixelSize;

struct Box {
  std::vector<double> low, high;
  std::size_t size() const { return low.size(); }
  bool contains(std::span<const float> x) const;
  bool operator==(const Box&) const = default;
};

struct EnvSpec {
  std::string name;
  Box observation;  // bounds of the low-dimensional observation (observe())
  std::vector<std::string> observation_names;
  int action_dim = 1;                  // actions live in [-1, 1]^action_dim
  std::int64_t max_episode_steps = 0;  // time limit: reaching it truncates (never terminates)
  std::vector<std::string> physical_state_names;  // what physical_state() holds, in order
  int rgb_width = 0, rgb_height = 0;              // size of render_rgb()
  nlohmann::json config;                          // the resolved configuration (every constant)
  // Every field: registry_test compares env_spec with a built env's spec through it, so a
  // field added later is compared too.
  bool operator==(const EnvSpec&) const = default;
};

struct StepResult {
  double reward = 0;
  bool terminated = false;  // the MDP reached a terminal state: do not bootstrap
  bool truncated = false;   // the time limit cut the episode: bootstrap through it
  bool done() const { return terminated || truncated; }
};

class Env {
 public:
  virtual ~Env() = default;
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  const EnvSpec& spec() const { return spec_; }

  // Reseeds this instance's RNG and starts a new episode.
  void reset(std::uint64_t seed);
  // Starts a new episode, continuing the RNG stream (successive episodes differ).
  void reset();

  // Validates the action (length action_dim, finite: otherwise Error), clips it to [-1, 1],
  // advances the physics by one step. Throws Error if called before reset() or after the
  // episode ended (terminated or truncated) without a reset() in between.
  StepResult step(std::span<const double> action);

  std::int64_t elapsed_steps() const { return elapsed_; }
  bool episode_over() const { return over_; }

  // Low-dimensional observation, spec().observation.size() floats.
  virtual void observe(std::span<float> out) const = 0;
  // 84x84 grayscale observation, row-major, kPixelCount bytes.
  virtual void render_gray(std::span<std::uint8_t> out) const = 0;
  // Colour frame for people (videos), spec().rgb_width x spec().rgb_height.
  virtual render::RgbImage render_rgb() const = 0;

  // The exact physical state (see spec().physical_state_names).
  virtual std::vector<double> physical_state() const = 0;
  // Sets it exactly: Error on a wrong length or a non-finite value. Does not touch the step
  // counter; resets the "episode over" flag so stepping can continue from the new state.
  void set_physical_state(std::span<const double> state);

  Rng& rng() { return rng_; }

 protected:
  explicit Env(EnvSpec spec) : spec_(std::move(spec)) {}

  struct Outcome {
    double reward = 0;
    bool terminated = false;
  };
  // Draw the initial state of an episode from rng().
  virtual void reset_impl() = 0;
  // Advance one step with an action already checked and clipped to [-1, 1]^N.
  virtual Outcome step_impl(std::span<const double> action) = 0;
  // Set the state; the base class already checked length and finiteness.
  virtual void set_physical_state_impl(std::span<const double> state) = 0;
  // Lengths set_physical_state accepts (default: exactly physical_state_names.size()).
  virtual bool accepts_state_length(std::size_t n) const {
    return n == spec_.physical_state_names.size();
  }

  EnvSpec spec_;

 private:
  Rng rng_{0};
  std::int64_t elapsed_ = 0;
  bool started_ = false;
  bool over_ = false;
};

// After a step: Error "<where>: the state [and the reward] became non-finite (name = value,
// ...): the environment's arithmetic overflowed" when the physical state or the reward is not
// finite (a huge state set by hand overflows the physics), else nothing.
void require_finite_step(const Env& env, const StepResult& r, const std::string& where);

}  // namespace cdacn::env
