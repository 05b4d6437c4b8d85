// The scripted acrobot policy (docs/env/acrobot.md): a swing-up in two phases, bang-bang
// energy pumping and then energy shaping through collocated partial feedback linearisation
// (Spong 1995/1996), and a discrete LQR that catches and balances near upright. All of it is
// computed from the environment's own equations (Acrobot::accelerations, Acrobot::energy,
// Acrobot::integrate), so the same code serves both presets and any other settings.
#include <algorithm>
#include <array>
#include <cmath>
#include <memory>

#include "core/error.hpp"
#include "env/acrobot/controller.hpp"

namespace cdacn::env {

namespace {

constexpr int kN = 4;  // state dimension
using Vec = std::array<double, kN>;
using Mat = std::array<double, kN * kN>;  // row-major

double& at(Mat& m, int i, int j) { return m[i * kN + j]; }
double at(const Mat& m, int i, int j) { return m[i * kN + j]; }

// Deviation from upright (theta1 = pi, theta2 = 0, at rest), angles wrapped to [-pi, pi].
Vec upright_error(const Acrobot::State& s) {
  return {Acrobot::wrap_angle(s.theta1 - M_PI), Acrobot::wrap_angle(s.theta2), s.dtheta1,
          s.dtheta2};
}

Acrobot::State upright_plus(const Vec& x) { return {M_PI + x[0], x[1], x[2], x[3]}; }

// The one-step map in error coordinates (no wrap: the linearisation point sits on the wrap).
Vec step_error(const Acrobot& env, const Vec& x, double tau) {
  const Acrobot::State n = env.integrate(upright_plus(x), tau);
  return {n.theta1 - M_PI, n.theta2, n.dtheta1, n.dtheta2};
}

struct Linearisation {
  Mat A{};
  Vec B{};
};

// Central finite differences of the env's own one-step map around upright, tau = 0.
Linearisation linearise_upright(const Acrobot& env) {
  constexpr double eps = 1e-6;
  Linearisation lin;
  for (int j = 0; j < kN; ++j) {
    Vec plus{}, minus{};
    plus[j] = eps;
    minus[j] = -eps;
    const Vec fp = step_error(env, plus, 0.0), fm = step_error(env, minus, 0.0);
    for (int i = 0; i < kN; ++i) at(lin.A, i, j) = (fp[i] - fm[i]) / (2 * eps);
  }
  const Vec zero{};
  const Vec fp = step_error(env, zero, eps), fm = step_error(env, zero, -eps);
  for (int i = 0; i < kN; ++i) lin.B[i] = (fp[i] - fm[i]) / (2 * eps);
  return lin;
}

struct Lqr {
  Vec K{};  // tau = -K x
  Mat P{};  // cost-to-go x'Px
};

// Discrete-time LQR by Riccati iteration to a fixed point:
//   K = (r + B'PB)^-1 B'PA,   P <- Q + A'P(A - BK).
Lqr solve_lqr(const Linearisation& lin, const Vec& q, double r) {
  const Mat& A = lin.A;
  const Vec& B = lin.B;
  Lqr out;
  for (int i = 0; i < kN; ++i) at(out.P, i, i) = q[i];
  for (int iter = 0; iter < 100000; ++iter) {
    const Mat& P = out.P;
    Vec PB{};  // P B
    for (int i = 0; i < kN; ++i)
      for (int k = 0; k < kN; ++k) PB[i] += at(P, i, k) * B[k];
    double s = r;  // r + B'PB
    for (int i = 0; i < kN; ++i) s += B[i] * PB[i];
    Vec K{};  // (B'PA) / s
    for (int j = 0; j < kN; ++j) {
      for (int i = 0; i < kN; ++i) K[j] += PB[i] * at(A, i, j);
      K[j] /= s;
    }
    Mat closed = A;  // A - B K
    for (int i = 0; i < kN; ++i)
      for (int j = 0; j < kN; ++j) at(closed, i, j) -= B[i] * K[j];
    Mat PC{};  // P (A - BK)
    for (int i = 0; i < kN; ++i)
      for (int j = 0; j < kN; ++j)
        for (int k = 0; k < kN; ++k) at(PC, i, j) += at(P, i, k) * at(closed, k, j);
    Mat next{};
    double change = 0, size = 0;
    for (int i = 0; i < kN; ++i)
      for (int j = 0; j < kN; ++j) {
        double v = i == j ? q[i] : 0.0;
        for (int k = 0; k < kN; ++k) v += at(A, k, i) * at(PC, k, j);
        at(next, i, j) = v;
      }
    for (int i = 0; i < kN; ++i)
      for (int j = 0; j < kN; ++j) {
        // Symmetrise: rounding would otherwise let P drift off symmetric.
        const double v = 0.5 * (at(next, i, j) + at(next, j, i));
        change = std::max(change, std::abs(v - at(P, i, j)));
        size = std::max(size, std::abs(v));
      }
    for (int i = 0; i < kN; ++i)
      for (int j = 0; j < kN; ++j) at(out.P, i, j) = 0.5 * (at(next, i, j) + at(next, j, i));
    out.K = K;
    if (!std::isfinite(size)) throw Error("acrobot controller: the LQR Riccati iteration diverged");
    if (change <= 1e-12 * std::max(1.0, size)) return out;
  }
  return out;
}

double quadratic(const Mat& P, const Vec& x) {
  double v = 0;
  for (int i = 0; i < kN; ++i)
    for (int j = 0; j < kN; ++j) v += x[i] * at(P, i, j) * x[j];
  return v;
}

// Collocated partial feedback linearisation: the elbow torque that gives link 2 the angular
// acceleration v. ddtheta2 is affine in tau, so two evaluations of the env's equations
// recover it exactly (no second copy of the dynamics to keep in sync).
double torque_for_elbow_acceleration(const Acrobot& env, const Acrobot::State& s, double v) {
  const double a0 = env.accelerations(s, 0.0).ddtheta2;
  const double a1 = env.accelerations(s, 1.0).ddtheta2;
  return (v - a0) / (a1 - a0);
}

// Energy shaping (Spong 1996, Xin & Kaneda): link 2 is held near straight by a PD term,
// plus a push in the direction of link 1's swing scaled by the energy still missing. With
// link 2 straight and E = E_top the remaining motion is the homoclinic orbit that ends at
// rest upright, where the LQR takes over.
double energy_shaping_torque(const Acrobot& env, const Acrobot::State& s, double e_missing,
                             const AcrobotControllerGains& g) {
  const double pump = std::clamp(e_missing * s.dtheta1, -g.pump_max, g.pump_max);
  const double v = -g.kp * Acrobot::wrap_angle(s.theta2) - g.kd * s.dtheta2 + g.ke * pump;
  return torque_for_elbow_acceleration(env, s, v);
}

// The power the elbow motor puts in is tau * dtheta2 (the pivot is passive), so full torque
// in the direction of dtheta2 adds energy as fast as the motor allows; its sign flips once
// the energy target is passed.
double bang_bang_torque(const Acrobot::State& s, double e_missing, double torque_max) {
  return e_missing * s.dtheta2 >= 0 ? torque_max : -torque_max;
}

struct Plan {
  Lqr lqr;
  double e_target;  // energy the swing-up aims for
  bool shaping;     // the motor can hold link 2 against gravity: energy shaping is possible
};

Plan plan_for(const Acrobot& env, const AcrobotControllerGains& g) {
  const auto& c = env.config();
  const Vec q{g.q_angle, g.q_angle, g.q_vel, g.q_vel};
  Plan p{solve_lqr(linearise_upright(env), q, g.r), env.energy({M_PI, 0.0, 0.0, 0.0}),
         c.torque_scale >= c.m2 * c.lc2 * c.g};
  // Gymnasium's task ends as soon as the tip is high enough: pump without limit.
  if (c.reward == "gymnasium") p.e_target = HUGE_VAL;
  return p;
}

}  // namespace

Controller make_acrobot_controller_with_gains(const Env& env, const AcrobotControllerGains& gains) {
  const auto* acrobot = dynamic_cast<const Acrobot*>(&env);
  if (!acrobot)
    throw Error("the acrobot controller needs an acrobot environment, got '" + env.spec().name +
                "'");
  auto plan = std::make_shared<const Plan>(plan_for(*acrobot, gains));
  return [plan, gains](const Env& e, std::span<double> action) {
    const auto* a = dynamic_cast<const Acrobot*>(&e);
    if (!a) throw Error("the acrobot controller needs an acrobot environment");
    const Acrobot::State& s = a->state();
    const double torque_max = a->config().torque_scale;
    const Vec x = upright_error(s);
    double tau;
    if (quadratic(plan->lqr.P, x) < gains.catch_cost) {
      tau = 0;
      for (int i = 0; i < kN; ++i) tau -= plan->lqr.K[i] * x[i];
    } else {
      const double e_missing = plan->e_target - a->energy(s);
      tau = plan->shaping && e_missing < gains.bang_margin
                ? energy_shaping_torque(*a, s, e_missing, gains)
                : bang_bang_torque(s, e_missing, torque_max);
    }
    action[0] = std::clamp(tau / torque_max, -1.0, 1.0);
  };
}

Controller make_acrobot_controller(const Env& env) {
  return make_acrobot_controller_with_gains(env, AcrobotControllerGains{});
}

}  // namespace cdacn::env
