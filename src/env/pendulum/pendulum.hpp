#pragma once
// Pendulum: Gymnasium's Pendulum-v1, exactly, as an outside yardstick (docs/env/pendulum.md).
// Not in the thesis. theta = 0 is upright; the action a in [-1, 1] is torque u = max_torque*a.
// This folder: pendulum.cpp the config, spec and dynamics; render.cpp the pictures;
// controller.hpp/.cpp the scripted policy.
#include "core/params.hpp"
#include "env/env.hpp"
#include "env/registry.hpp"

namespace cdacn::env {

// Python's ((x + pi) % (2 pi)) - pi: the angle in [-pi, pi) (Gymnasium's angle_normalize).
double angle_normalize(double x);

class Pendulum final : public Env {
 public:
  struct Config {
    double max_torque = 2.0;
    double dt = 0.05;
    double g = 10.0;
    double m = 1.0;
    double l = 1.0;
    double max_speed = 8.0;
    double init_angle = M_PI;  // reset draws theta uniform in [-init_angle, init_angle]
    double init_speed = 1.0;   // and theta_dot uniform in [-init_speed, init_speed]
    std::int64_t max_episode_steps = 200;
    ParamSet params();
  };

  // The spec an instance built from `config` has, without building it (the registry's
  // env_spec: callers that only need sizes do not pay for an instance).
  static EnvSpec spec_of(Config config);

  explicit Pendulum(const Config& config);

  void observe(std::span<float> out) const override;
  void render_gray(std::span<std::uint8_t> out) const override;
  render::RgbImage render_rgb() const override;
  std::vector<double> physical_state() const override { return {theta_, theta_dot_}; }

  const Config& config() const { return cfg_; }
  // The reward of Pendulum-v1 for a state and a torque u (already clipped).
  static double reward(double theta, double theta_dot, double u);

 protected:
  void reset_impl() override;
  Outcome step_impl(std::span<const double> action) override;
  void set_physical_state_impl(std::span<const double> s) override {
    theta_ = s[0];
    theta_dot_ = s[1];
  }

 private:
  Config cfg_;
  double theta_ = 0, theta_dot_ = 0;
};

std::unique_ptr<Env> make_pendulum(const Overrides& overrides);

}  // namespace cdacn::env
