#include "env/acrobot/acrobot.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace cdacn::env {

ParamSet Acrobot::Config::params() {
  ParamSet p(name);
  p.real("m1", m1, 1e-6, 1e3, "mass of link 1 (kg)")
      .real("m2", m2, 1e-6, 1e3, "mass of link 2 (kg)")
      .real("l1", l1, 1e-6, 1e3, "length of link 1 (m)")
      .real("l2", l2, 1e-6, 1e3, "length of link 2 (m): drawing, reward and termination only")
      .real("lc1", lc1, 0.0, 1e3, "pivot to centre of mass of link 1 (m)")
      .real("lc2", lc2, 0.0, 1e3, "elbow to centre of mass of link 2 (m)")
      .real("I1", I1, 1e-6, 1e3, "moment of inertia of link 1 about its centre of mass (kg m^2)")
      .real("I2", I2, 1e-6, 1e3, "moment of inertia of link 2 about its centre of mass (kg m^2)")
      .real("g", g, 0.0, 1e3, "gravity (m/s^2)")
      .real("dt", dt, 1e-5, 1.0, "control step (s); the torque is held constant over it")
      .integer("substeps", substeps, 1, 1000, "classic RK4 steps per control step")
      .real("torque_scale", torque_scale, 1e-6, 1e3, "elbow torque for a = 1 (N m)")
      .real("max_vel1", max_vel1, 1e-6, 1e6, "|dtheta1| clip after each step (rad/s)")
      .real("max_vel2", max_vel2, 1e-6, 1e6, "|dtheta2| clip after each step (rad/s)")
      .real("init_range", init_range, 0.0, M_PI,
            "reset: each state value uniform in [-init_range, init_range]")
      .choice("dynamics", dynamics, {"book", "nips"},
              "equations of motion: Sutton & Barto's book, or the NIPS paper's (no dtheta1^2 term)")
      .choice("reward", reward, {"thesis", "gymnasium"},
              "thesis: link height reward, no termination; gymnasium: -1 per step, ends when "
              "the tip rises above 1 m")
      .integer("max_episode_steps", max_episode_steps, 1, 1'000'000'000, "time limit (steps)");
  return p;
}

Acrobot::Config Acrobot::thesis_config() { return Config{}; }

Acrobot::Config Acrobot::gymnasium_config() {
  Config c;
  c.name = "acrobot-gymnasium";
  c.dt = 0.2;
  c.substeps = 1;
  c.torque_scale = 1.0;
  c.max_vel1 = 4 * M_PI;
  c.max_vel2 = 9 * M_PI;
  c.reward = "gymnasium";
  c.max_episode_steps = 500;
  return c;
}

namespace {

// The smallest float >= v: the observation is float, and a velocity clipped to exactly
// max_vel must not round past the spec's bound.
double float_ceiling(double v) {
  float f = static_cast<float>(v);
  if (static_cast<double>(f) < v) f = std::nextafter(f, HUGE_VALF);
  return f;
}

}  // namespace

EnvSpec Acrobot::spec_of(Config c) {
  EnvSpec s;
  s.name = c.name;
  const double v1 = float_ceiling(c.max_vel1), v2 = float_ceiling(c.max_vel2);
  s.observation = {{-1.0, -1.0, -1.0, -1.0, -v1, -v2}, {1.0, 1.0, 1.0, 1.0, v1, v2}};
  s.observation_names = {"cos_theta1", "sin_theta1", "cos_theta2",
                         "sin_theta2", "dtheta1",    "dtheta2"};
  s.action_dim = 1;
  s.max_episode_steps = c.max_episode_steps;
  s.physical_state_names = {"theta1", "theta2", "dtheta1", "dtheta2"};
  s.rgb_width = s.rgb_height = 336;
  s.config = c.params().to_json();
  return s;
}

Acrobot::Coeffs Acrobot::coeffs_of(const Config& c) {
  Coeffs k;
  k.d1_const = c.m1 * c.lc1 * c.lc1 + c.m2 * (c.l1 * c.l1 + c.lc2 * c.lc2) + c.I1 + c.I2;
  k.d1_cos = 2.0 * c.m2 * c.l1 * c.lc2;
  k.d2_const = c.m2 * c.lc2 * c.lc2 + c.I2;
  k.d2_cos = c.m2 * c.l1 * c.lc2;
  k.m22 = c.m2 * c.lc2 * c.lc2 + c.I2;
  k.grav1 = (c.m1 * c.lc1 + c.m2 * c.l1) * c.g;
  k.grav2 = c.m2 * c.lc2 * c.g;
  return k;
}

Acrobot::Acrobot(const Config& config)
    : Env(spec_of(config)),
      cfg_(config),
      k_(coeffs_of(config)),
      book_(config.dynamics == "book"),
      gym_reward_(config.reward == "gymnasium") {}

Acrobot::Trig Acrobot::trig_of(const State& s) {
  Trig t;
  ::sincos(s.theta1, &t.s1, &t.c1);
  ::sincos(s.theta2, &t.s2, &t.c2);
  return t;
}

// Sutton & Barto's equations as Gymnasium writes them (d1, d2, phi1, phi2), with
// cos(x - pi/2) = sin x and sin(t1 + t2) = s1 c2 + c1 s2 from the two sincos at hand.
Acrobot::Accel Acrobot::accelerations(const State& s, const Trig& t, double tau) const {
  const double s12 = t.s1 * t.c2 + t.c1 * t.s2;
  const double d1 = k_.d1_const + k_.d1_cos * t.c2;
  const double d2 = k_.d2_const + k_.d2_cos * t.c2;
  const double h = k_.d2_cos;  // m2 l1 lc2
  const double phi2 = k_.grav2 * s12;
  const double phi1 = -h * s.dtheta2 * s.dtheta2 * t.s2 - 2.0 * h * s.dtheta2 * s.dtheta1 * t.s2 +
                      k_.grav1 * t.s1 + phi2;
  const double centrifugal = book_ ? h * s.dtheta1 * s.dtheta1 * t.s2 : 0.0;
  const double inv_d1 = 1.0 / d1;
  const double dd2 = (tau + d2 * inv_d1 * phi1 - centrifugal - phi2) / (k_.m22 - d2 * d2 * inv_d1);
  const double dd1 = -(d2 * dd2 + phi1) * inv_d1;
  return {dd1, dd2};
}

Acrobot::Accel Acrobot::accelerations(const State& s, double tau) const {
  return accelerations(s, trig_of(s), tau);
}

Acrobot::Deriv Acrobot::derivative(const State& s, const Trig& t, double tau) const {
  const Accel a = accelerations(s, t, tau);
  return {s.dtheta1, s.dtheta2, a.ddtheta1, a.ddtheta2};
}

// Classic RK4 with the torque held; `t` is trig_of(s), so the first stage costs no sincos.
Acrobot::State Acrobot::rk4_step(const State& s, const Trig& t, double tau, double h) const {
  auto along = [&s](const Deriv& k, double w) {
    return State{s.theta1 + w * k.dtheta1, s.theta2 + w * k.dtheta2, s.dtheta1 + w * k.ddtheta1,
                 s.dtheta2 + w * k.ddtheta2};
  };
  auto stage = [&](const State& x) { return derivative(x, trig_of(x), tau); };
  const double h2 = h / 2.0;
  const Deriv k1 = derivative(s, t, tau);
  const Deriv k2 = stage(along(k1, h2));
  const Deriv k3 = stage(along(k2, h2));
  const Deriv k4 = stage(along(k3, h));
  const double w = h / 6.0;
  return {s.theta1 + w * (k1.dtheta1 + 2.0 * k2.dtheta1 + 2.0 * k3.dtheta1 + k4.dtheta1),
          s.theta2 + w * (k1.dtheta2 + 2.0 * k2.dtheta2 + 2.0 * k3.dtheta2 + k4.dtheta2),
          s.dtheta1 + w * (k1.ddtheta1 + 2.0 * k2.ddtheta1 + 2.0 * k3.ddtheta1 + k4.ddtheta1),
          s.dtheta2 + w * (k1.ddtheta2 + 2.0 * k2.ddtheta2 + 2.0 * k3.ddtheta2 + k4.ddtheta2)};
}

Acrobot::State Acrobot::integrate(const State& s, const Trig& t, double tau) const {
  if (cfg_.substeps == 1) return rk4_step(s, t, tau, cfg_.dt);
  const double h = cfg_.dt / static_cast<double>(cfg_.substeps);
  State x = rk4_step(s, t, tau, h);
  for (std::int64_t i = 1; i < cfg_.substeps; ++i) x = rk4_step(x, trig_of(x), tau, h);
  return x;
}

Acrobot::State Acrobot::integrate(const State& s, double tau) const {
  return integrate(s, trig_of(s), tau);
}

double Acrobot::wrap_angle(double x) {
  constexpr double two_pi = 2.0 * M_PI;
  // Gymnasium subtracts 2 pi until inside; a far-away angle (only possible through
  // set_physical_state) is first brought near so the loop stays short.
  if (std::abs(x) > 64.0 * M_PI) x = std::remainder(x, two_pi);
  while (x > M_PI) x -= two_pi;
  while (x < -M_PI) x += two_pi;
  return x;
}

Acrobot::State Acrobot::wrap_and_clip(State n) const {
  n.theta1 = wrap_angle(n.theta1);
  n.theta2 = wrap_angle(n.theta2);
  n.dtheta1 = std::clamp(n.dtheta1, -cfg_.max_vel1, cfg_.max_vel1);
  n.dtheta2 = std::clamp(n.dtheta2, -cfg_.max_vel2, cfg_.max_vel2);
  return n;
}

Acrobot::State Acrobot::transition(const State& s, double tau) const {
  return wrap_and_clip(integrate(s, tau));
}

double Acrobot::energy(const State& s) const {
  const double c2 = std::cos(s.theta2);
  const double d1 = k_.d1_const + k_.d1_cos * c2;
  const double d2 = k_.d2_const + k_.d2_cos * c2;
  const double w1 = s.dtheta1, w2 = s.dtheta2;
  const double kinetic = 0.5 * (d1 * w1 * w1 + 2.0 * d2 * w1 * w2 + k_.m22 * w2 * w2);
  const double potential =
      -k_.grav1 * std::cos(s.theta1) - k_.grav2 * std::cos(s.theta1 + s.theta2);
  return kinetic + potential;
}

// cos(t1 + t2) = c1 c2 - s1 s2.
double Acrobot::tip_height_of(const Trig& t) const {
  return -cfg_.l1 * t.c1 - cfg_.l2 * (t.c1 * t.c2 - t.s1 * t.s2);
}
double Acrobot::tip_height(const State& s) const { return tip_height_of(trig_of(s)); }

// y1/l1 = -cos t1 and (y2 - y1)/l2 = -cos(t1 + t2): each link's direction dotted with "up".
double Acrobot::thesis_reward_of(const Trig& t) const {
  return 0.1 * 0.5 * (-t.c1 - (t.c1 * t.c2 - t.s1 * t.s2));
}
double Acrobot::thesis_reward(const State& s) const { return thesis_reward_of(trig_of(s)); }

// Gymnasium's -cos(t1) - cos(t1 + t2) > 1, i.e. the tip above height l1 (= 1) for unit links.
bool Acrobot::gymnasium_terminal_of(const Trig& t) const { return tip_height_of(t) > cfg_.l1; }
bool Acrobot::gymnasium_terminal(const State& s) const { return gymnasium_terminal_of(trig_of(s)); }

void Acrobot::reset_impl() {
  const double r = cfg_.init_range;
  s_.theta1 = rng().uniform(-r, r);
  s_.theta2 = rng().uniform(-r, r);
  s_.dtheta1 = rng().uniform(-r, r);
  s_.dtheta2 = rng().uniform(-r, r);
  trig_ = trig_of(s_);
}

Env::Outcome Acrobot::step_impl(std::span<const double> action) {
  s_ = wrap_and_clip(integrate(s_, trig_, cfg_.torque_scale * action[0]));
  trig_ = trig_of(s_);
  if (gym_reward_) {
    const bool done = gymnasium_terminal_of(trig_);
    return {done ? 0.0 : -1.0, done};
  }
  return {thesis_reward_of(trig_), false};
}

void Acrobot::observe(std::span<float> out) const {
  out[0] = static_cast<float>(trig_.c1);
  out[1] = static_cast<float>(trig_.s1);
  out[2] = static_cast<float>(trig_.c2);
  out[3] = static_cast<float>(trig_.s2);
  out[4] = static_cast<float>(s_.dtheta1);
  out[5] = static_cast<float>(s_.dtheta2);
}

std::unique_ptr<Env> make_acrobot(const Overrides& overrides) {
  return build_env<Acrobot>(Acrobot::thesis_config(), overrides);
}

std::unique_ptr<Env> make_acrobot_gymnasium(const Overrides& overrides) {
  return build_env<Acrobot>(Acrobot::gymnasium_config(), overrides);
}

}  // namespace cdacn::env
