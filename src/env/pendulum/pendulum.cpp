#include "env/pendulum/pendulum.hpp"

#include <algorithm>
#include <cmath>

namespace cdacn::env {

double angle_normalize(double x) {
  // Python's float modulo: the result takes the sign of the divisor.
  const double two_pi = 2.0 * M_PI;
  double m = std::fmod(x + M_PI, two_pi);
  if (m != 0.0) {
    if (m < 0) m += two_pi;
  } else {
    m = 0.0;
  }
  return m - M_PI;
}

ParamSet Pendulum::Config::params() {
  ParamSet p("pendulum");
  p.real("max_torque", max_torque, 1e-6, 1e3, "torque for a = 1 (N m)")
      .real("dt", dt, 1e-5, 1.0, "time step (s), one explicit Euler step")
      .real("g", g, 0.0, 1e3, "gravity (m/s^2)")
      .real("m", m, 1e-6, 1e3, "rod mass (kg)")
      .real("l", l, 1e-6, 1e3, "rod length (m)")
      .real("max_speed", max_speed, 1e-6, 1e3, "angular speed limit (rad/s)")
      .real("init_angle", init_angle, 0.0, M_PI, "reset: |theta| bound of the uniform draw")
      .real("init_speed", init_speed, 0.0, 1e3, "reset: |theta_dot| bound of the uniform draw")
      .integer("max_episode_steps", max_episode_steps, 1, 1'000'000'000, "time limit (steps)");
  return p;
}

EnvSpec Pendulum::spec_of(Config c) {
  EnvSpec s;
  s.name = "pendulum";
  s.observation = {{-1.0, -1.0, -c.max_speed}, {1.0, 1.0, c.max_speed}};
  s.observation_names = {"cos_theta", "sin_theta", "theta_dot"};
  s.action_dim = 1;
  s.max_episode_steps = c.max_episode_steps;
  s.physical_state_names = {"theta", "theta_dot"};
  s.rgb_width = s.rgb_height = 336;
  s.config = c.params().to_json();
  return s;
}

Pendulum::Pendulum(const Config& config) : Env(spec_of(config)), cfg_(config) {}

double Pendulum::reward(double theta, double theta_dot, double u) {
  const double th = angle_normalize(theta);
  return -(th * th + 0.1 * theta_dot * theta_dot + 0.001 * u * u);
}

void Pendulum::reset_impl() {
  theta_ = rng().uniform(-cfg_.init_angle, cfg_.init_angle);
  theta_dot_ = rng().uniform(-cfg_.init_speed, cfg_.init_speed);
}

Env::Outcome Pendulum::step_impl(std::span<const double> action) {
  const double u = cfg_.max_torque * action[0];
  const double r = reward(theta_, theta_dot_, u);
  const double acc =
      3.0 * cfg_.g / (2.0 * cfg_.l) * std::sin(theta_) + 3.0 / (cfg_.m * cfg_.l * cfg_.l) * u;
  theta_dot_ = std::clamp(theta_dot_ + acc * cfg_.dt, -cfg_.max_speed, cfg_.max_speed);
  theta_ += theta_dot_ * cfg_.dt;
  return {r, false};
}

void Pendulum::observe(std::span<float> out) const {
  out[0] = static_cast<float>(std::cos(theta_));
  out[1] = static_cast<float>(std::sin(theta_));
  out[2] = static_cast<float>(theta_dot_);
}

std::unique_ptr<Env> make_pendulum(const Overrides& overrides) {
  return build_env<Pendulum>(Pendulum::Config{}, overrides);
}

}  // namespace cdacn::env
