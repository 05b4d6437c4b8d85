#pragma once
// Acrobot (thesis VIII.A, docs/env/acrobot.md): a two-link pendulum hanging from a fixed pivot,
// driven by a torque at the joint between the links (the "elbow"). One code path, two presets:
//   "acrobot"            the thesis task: torque 5a, |dtheta| <= 5, reward = height of the
//                        links (+0.1 upright, -0.1 hanging), no termination, time limit only.
//   "acrobot-gymnasium"  Gymnasium's Acrobot-v1 exactly ("book" dynamics, dt 0.2, one RK4
//                        step, |dtheta1| <= 4 pi, |dtheta2| <= 9 pi) with continuous torque = a,
//                        reward -1 per step (0 on the terminal step), terminal when the tip
//                        rises above height 1.
// Angles: theta1 = 0 is link 1 hanging straight down, theta2 is link 2 relative to link 1;
// positive angles turn counter-clockwise as drawn (x right, y up), as in Gymnasium.
// See docs/env/acrobot.md for every constant and the reasons behind the defaults.
// This folder: acrobot.cpp the config, spec and dynamics; render.cpp the pictures;
// controller.hpp/.cpp the scripted policy.
#include <cmath>
#include <cstdint>
#include <string>

#include "core/params.hpp"
#include "env/env.hpp"
#include "env/registry.hpp"

namespace cdacn::env {

class Acrobot final : public Env {
 public:
  struct Config {
    std::string name = "acrobot";  // the registry name (not a setting: it names the preset)
    // Sutton & Barto "book" acrobot: masses, lengths, centre-of-mass positions, moments of
    // inertia about the centres of mass, gravity.
    double m1 = 1.0, m2 = 1.0;
    double l1 = 1.0, l2 = 1.0;
    double lc1 = 0.5, lc2 = 0.5;
    double I1 = 1.0, I2 = 1.0;
    double g = 9.8;
    double dt = 0.05;                       // control step (s): the torque is held over it
    std::int64_t substeps = 1;              // classic RK4 steps per control step
    double torque_scale = 5.0;              // tau = torque_scale * a
    double max_vel1 = 5.0, max_vel2 = 5.0;  // velocity clip after each step (rad/s)
    double init_range = 0.1;        // reset: each state value uniform in [-init_range, init_range]
    std::string dynamics = "book";  // "book" | "nips" (drops the dtheta1^2 term)
    std::string reward = "thesis";  // "thesis" (height, no termination) | "gymnasium" (-1/0)
    std::int64_t max_episode_steps = 500;
    ParamSet params();
  };
  static Config thesis_config();
  static Config gymnasium_config();
  // The spec an instance built from `config` has, without building it (the registry's
  // env_spec: callers that only need sizes do not pay for an instance).
  static EnvSpec spec_of(Config config);

  // The physical state, in the order of physical_state().
  struct State {
    double theta1 = 0, theta2 = 0, dtheta1 = 0, dtheta2 = 0;
  };
  struct Accel {
    double ddtheta1 = 0, ddtheta2 = 0;
  };

  explicit Acrobot(const Config& config);

  void observe(std::span<float> out) const override;
  void render_gray(std::span<std::uint8_t> out) const override;
  render::RgbImage render_rgb() const override;
  std::vector<double> physical_state() const override {
    return {s_.theta1, s_.theta2, s_.dtheta1, s_.dtheta2};
  }

  const Config& config() const { return cfg_; }
  const State& state() const { return s_; }

  // --- The equations, one function each (public: the tests and the controller use them). ---
  // Angular accelerations for a state and an elbow torque tau (N m).
  Accel accelerations(const State& s, double tau) const;
  // The control step without wrap or clip: `substeps` RK4 steps of dt/substeps, tau held.
  State integrate(const State& s, double tau) const;
  // The full transition: integrate, wrap the angles, clip the velocities.
  State transition(const State& s, double tau) const;
  // Total mechanical energy (J), zero potential at the pivot height.
  double energy(const State& s) const;
  // Height of the tip of link 2 above the pivot (m).
  double tip_height(const State& s) const;
  // Thesis reward: 1/10 * 1/2 * (y1/l1 + (y2 - y1)/l2).
  double thesis_reward(const State& s) const;
  // Gymnasium's termination: -cos(t1) - cos(t1 + t2) > 1 (for unit links: tip above 1 m).
  bool gymnasium_terminal(const State& s) const;
  // Gymnasium's wrap() to [-pi, pi] (values already inside, +-pi included, are unchanged).
  static double wrap_angle(double x);

 protected:
  void reset_impl() override;
  Outcome step_impl(std::span<const double> action) override;
  void set_physical_state_impl(std::span<const double> s) override {
    s_ = {s[0], s[1], s[2], s[3]};
    trig_ = trig_of(s_);
  }

 private:
  // Constants of the equations of motion, combined once at construction.
  struct Coeffs {
    double d1_const, d1_cos;  // d1 = d1_const + d1_cos cos t2
    double d2_const, d2_cos;  // d2 = d2_const + d2_cos cos t2 (d2_cos = m2 l1 lc2)
    double m22;               // m2 lc2^2 + I2
    double grav1, grav2;      // (m1 lc1 + m2 l1) g and m2 lc2 g
  };
  static Coeffs coeffs_of(const Config& c);
  // sin and cos of both angles: what the equations, the reward and the termination need.
  struct Trig {
    double s1, c1, s2, c2;
  };
  static Trig trig_of(const State& s);
  struct Deriv {
    double dtheta1, dtheta2, ddtheta1, ddtheta2;
  };
  Accel accelerations(const State& s, const Trig& t, double tau) const;
  Deriv derivative(const State& s, const Trig& t, double tau) const;
  State rk4_step(const State& s, const Trig& t, double tau, double h) const;
  State integrate(const State& s, const Trig& t, double tau) const;
  State wrap_and_clip(State s) const;
  double thesis_reward_of(const Trig& t) const;
  double tip_height_of(const Trig& t) const;
  bool gymnasium_terminal_of(const Trig& t) const;

  Config cfg_;
  Coeffs k_;
  bool book_ = true;         // dynamics == "book"
  bool gym_reward_ = false;  // reward == "gymnasium"
  State s_;
  Trig trig_{0, 1, 0, 1};  // trig_of(s_), kept in step with s_: the next step's first RK4
                           // stage and this step's reward share it
};

std::unique_ptr<Env> make_acrobot(const Overrides& overrides);
std::unique_ptr<Env> make_acrobot_gymnasium(const Overrides& overrides);

}  // namespace cdacn::env
