// Tests of the acrobot environments: agreement with an independent reference of Gymnasium's
// Acrobot-v1 written here from the Lagrangian, hand-computed accelerations, conservation
// laws and symmetry, rewards, limits, termination vs truncation, the controller's swing-up
// and balancing, the env checker, seeding, settings and the 84x84 picture.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <vector>

#include "core/error.hpp"
#include "env/acrobot/acrobot.hpp"
#include "env/acrobot/controller.hpp"
#include "env/env_checker.hpp"
#include "env/pendulum/pendulum.hpp"
#include "env/registry.hpp"

// Counts heap allocations, to check that step() makes none. (GCC mistakes the malloc/free
// pair inside these replacements for a new/free mismatch where it inlines them.)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
static std::atomic<long> g_allocations{0};
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace cdacn::env {
namespace {

// ---------------------------------------------------------------------------------------
// Reference: Acrobot-v1 derived from scratch.
// Generalised coordinates q = (q1, q2): q1 the angle of link 1 from hanging down, q2 link 2
// relative to link 1. Centres of mass: p1 = lc1 (sin q1, -cos q1),
// p2 = l1 (sin q1, -cos q1) + lc2 (sin(q1+q2), -cos(q1+q2)). With inertias I1, I2 about the
// centres of mass, T = 1/2 qd' M(q) qd and V = -(m1 lc1 + m2 l1) g cos q1 - m2 lc2 g cos(q1+q2),
// and the Euler-Lagrange equations are M(q) qdd + C(q, qd) + G(q) = (0, tau) with
//   M11 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2) + I1 + I2
//   M12 = m2 (lc2^2 + l1 lc2 cos q2) + I2,   M22 = m2 lc2^2 + I2
//   C1 = -m2 l1 lc2 sin q2 (2 qd1 qd2 + qd2^2),   C2 = m2 l1 lc2 sin q2 qd1^2
//   G1 = (m1 lc1 + m2 l1) g sin q1 + m2 lc2 g sin(q1 + q2),   G2 = m2 lc2 g sin(q1 + q2).
// The 2x2 system is solved by Cramer's rule.
struct RefState {
  double q1, q2, w1, w2;
};

RefState ref_derivative(const RefState& s, double tau) {
  const double m1 = 1, m2 = 1, l1 = 1, lc1 = 0.5, lc2 = 0.5, I1 = 1, I2 = 1, g = 9.8;
  const double M11 =
      m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2 * l1 * lc2 * std::cos(s.q2)) + I1 + I2;
  const double M12 = m2 * (lc2 * lc2 + l1 * lc2 * std::cos(s.q2)) + I2;
  const double M22 = m2 * lc2 * lc2 + I2;
  const double C1 = -m2 * l1 * lc2 * std::sin(s.q2) * (2 * s.w1 * s.w2 + s.w2 * s.w2);
  const double C2 = m2 * l1 * lc2 * std::sin(s.q2) * s.w1 * s.w1;
  const double G2 = m2 * lc2 * g * std::sin(s.q1 + s.q2);
  const double G1 = (m1 * lc1 + m2 * l1) * g * std::sin(s.q1) + G2;
  const double b1 = -C1 - G1, b2 = tau - C2 - G2;
  const double det = M11 * M22 - M12 * M12;
  return {s.w1, s.w2, (b1 * M22 - M12 * b2) / det, (M11 * b2 - M12 * b1) / det};
}

RefState ref_rk4(const RefState& s, double tau, double h) {
  auto add = [](const RefState& a, const RefState& k, double w) {
    return RefState{a.q1 + w * k.q1, a.q2 + w * k.q2, a.w1 + w * k.w1, a.w2 + w * k.w2};
  };
  const RefState k1 = ref_derivative(s, tau);
  const RefState k2 = ref_derivative(add(s, k1, h / 2), tau);
  const RefState k3 = ref_derivative(add(s, k2, h / 2), tau);
  const RefState k4 = ref_derivative(add(s, k3, h), tau);
  RefState out = s;
  out = add(out, k1, h / 6);
  out = add(out, k2, h / 3);
  out = add(out, k3, h / 3);
  out = add(out, k4, h / 6);
  return out;
}

double ref_wrap(double x) {  // Gymnasium's wrap(x, -pi, pi)
  while (x > M_PI) x -= 2 * M_PI;
  while (x < -M_PI) x += 2 * M_PI;
  return x;
}

RefState ref_gym_step(const RefState& s, double action) {
  const double tau = std::clamp(action, -1.0, 1.0);  // continuous torque = a, clipped
  RefState n = ref_rk4(s, tau, 0.2);
  n.q1 = ref_wrap(n.q1);
  n.q2 = ref_wrap(n.q2);
  n.w1 = std::min(std::max(n.w1, -4 * M_PI), 4 * M_PI);
  n.w2 = std::min(std::max(n.w2, -9 * M_PI), 9 * M_PI);
  return n;
}

bool ref_terminal(const RefState& s) { return -std::cos(s.q1) - std::cos(s.q2 + s.q1) > 1.0; }

double angle_gap(double a, double b) { return std::abs(ref_wrap(a - b)); }

Acrobot& as_acrobot(Env& env) { return dynamic_cast<Acrobot&>(env); }

void set_state(Env& env, double t1, double t2, double w1, double w2) {
  const double s[4] = {t1, t2, w1, w2};
  env.set_physical_state(s);
}

StepResult step(Env& env, double a) {
  const double action[1] = {a};
  return env.step(action);
}

// ---------------------------------------------------------------------------------------

TEST(AcrobotGymnasium, AgreesWithIndependentReferenceOver60Steps) {
  auto env = make_acrobot_gymnasium({});
  env->reset(0);
  const std::vector<RefState> starts = {
      {0.0, 0.0, 0.0, 0.0},   {0.05, -0.08, 0.03, 0.09}, {-0.1, 0.1, -0.1, 0.1},
      {1.0, -2.0, 3.0, -5.0}, {2.5, 1.5, -4.0, 8.0},     {-3.0, 0.3, 12.0, -27.0},
  };
  int terminations = 0;
  for (std::size_t k = 0; k < starts.size(); ++k) {
    RefState ref = starts[k];
    set_state(*env, ref.q1, ref.q2, ref.w1, ref.w2);
    std::vector<float> obs(6);
    for (int t = 0; t < 60; ++t) {
      // Saturating, out-of-range, zero and in-between torques.
      const double pattern[] = {1.0, -1.0, 0.0, 0.5, 3.0, -7.0, 1.0, 1.0, -0.25, -1.0};
      const double a = pattern[(t + k) % 10] * (t % 7 == 3 ? 0.6 : 1.0);
      ref = ref_gym_step(ref, a);
      const StepResult r = step(*env, a);
      const auto s = env->physical_state();
      ASSERT_LT(angle_gap(s[0], ref.q1), 1e-6) << "start " << k << " step " << t;
      ASSERT_LT(angle_gap(s[1], ref.q2), 1e-6) << "start " << k << " step " << t;
      ASSERT_NEAR(s[2], ref.w1, 1e-6) << "start " << k << " step " << t;
      ASSERT_NEAR(s[3], ref.w2, 1e-6) << "start " << k << " step " << t;
      env->observe(obs);
      EXPECT_NEAR(obs[0], std::cos(ref.q1), 1e-6);
      EXPECT_NEAR(obs[1], std::sin(ref.q1), 1e-6);
      EXPECT_NEAR(obs[2], std::cos(ref.q2), 1e-6);
      EXPECT_NEAR(obs[3], std::sin(ref.q2), 1e-6);
      EXPECT_NEAR(obs[4], ref.w1, 1e-5);
      EXPECT_NEAR(obs[5], ref.w2, 1e-5);
      ASSERT_EQ(r.terminated, ref_terminal(ref)) << "start " << k << " step " << t;
      EXPECT_EQ(r.reward, ref_terminal(ref) ? 0.0 : -1.0);
      EXPECT_FALSE(r.truncated);
      if (r.terminated) {
        ++terminations;
        env->set_physical_state(s);  // keep following the same trajectory
      }
    }
  }
  EXPECT_GT(terminations, 0);  // the comparison covered the terminal test as well
}

TEST(Acrobot, StepAndObserveDoNotAllocate) {
  for (auto make : {make_acrobot, make_acrobot_gymnasium}) {
    auto env = make({});
    env->reset(0);
    float obs[6];
    const double action[1] = {0.7};
    const long before = g_allocations.load();
    for (int t = 0; t < 400; ++t) {
      env->step(action);
      env->observe(obs);
      if (env->episode_over()) env->reset();
    }
    EXPECT_EQ(g_allocations.load(), before) << env->spec().name;
    const auto state = env->physical_state();  // returns a vector: the counter does count
    EXPECT_GT(g_allocations.load(), before);
  }
}

TEST(Acrobot, HangingAtRestIsAnExactEquilibrium) {
  for (auto make : {make_acrobot, make_acrobot_gymnasium}) {
    auto env = make({});
    env->reset(0);
    set_state(*env, 0, 0, 0, 0);
    for (int t = 0; t < 20; ++t) step(*env, 0.0);
    EXPECT_EQ(env->physical_state(), (std::vector<double>{0, 0, 0, 0}));
  }
}

// Horizontal link 1, link 2 straight, at rest: M11 = 4.5, M12 = 1.75, M22 = 1.25,
// det = 2.5625, G1 = 1.5 * 9.8 + 0.5 * 9.8 = 19.6, G2 = 4.9. By Cramer's rule
// qdd1 = (-G1 M22 + M12 (G2 - tau)) / det, qdd2 = (-M11 (G2 - tau) + M12 G1) / det.
TEST(Acrobot, AccelerationsFromHorizontalRestMatchHandComputation) {
  auto env = make_acrobot({});
  const auto& a = as_acrobot(*env);
  const Acrobot::Accel free = a.accelerations({M_PI / 2, 0, 0, 0}, 0.0);
  EXPECT_NEAR(free.ddtheta1, -15.925 / 2.5625, 1e-12);  // -6.2146...
  EXPECT_NEAR(free.ddtheta2, 12.25 / 2.5625, 1e-12);    // +4.7805...
  const Acrobot::Accel pushed = a.accelerations({M_PI / 2, 0, 0, 0}, 1.0);
  EXPECT_NEAR(pushed.ddtheta1, -17.675 / 2.5625, 1e-12);
  EXPECT_NEAR(pushed.ddtheta2, 16.75 / 2.5625, 1e-12);
  // One short step from there: at rest the accelerations do not change to first order
  // (they depend on the velocities only quadratically), so dtheta = qdd dt + O(dt^3) and
  // theta = theta0 + qdd dt^2 / 2 + O(dt^4).
  auto fine = make_acrobot({{"dt", "0.001"}});
  fine->reset(0);
  set_state(*fine, M_PI / 2, 0, 0, 0);
  step(*fine, 0.2);  // tau = 5 * 0.2 = 1
  const auto s = fine->physical_state();
  EXPECT_NEAR(s[2], -17.675 / 2.5625 * 1e-3, 1e-8);
  EXPECT_NEAR(s[3], 16.75 / 2.5625 * 1e-3, 1e-8);
  EXPECT_NEAR(s[0] - M_PI / 2, -17.675 / 2.5625 * 0.5e-6, 1e-11);
  EXPECT_NEAR(s[1], 16.75 / 2.5625 * 0.5e-6, 1e-11);
}

// The "nips" variant drops m2 l1 lc2 dtheta1^2 sin(theta2) from the ddtheta2 numerator. At
// theta2 = pi/2 (cos 0): d1 = 3.5, d2 = 1.25, denominator 1.25 - 1.25^2/3.5, term 0.5 * 4.
TEST(Acrobot, NipsDynamicsDropOnlyTheCentrifugalTerm) {
  auto book = make_acrobot({});
  auto nips = make_acrobot({{"dynamics", "nips"}});
  const Acrobot::State s{0.0, M_PI / 2, 2.0, 0.0};
  const auto ab = as_acrobot(*book).accelerations(s, 0.3);
  const auto an = as_acrobot(*nips).accelerations(s, 0.3);
  const double denom = 1.25 - 1.25 * 1.25 / 3.5;
  EXPECT_NEAR(ab.ddtheta2 - an.ddtheta2, -2.0 / denom, 1e-12);
  // Without link-1 velocity the two agree exactly.
  const Acrobot::State still{0.4, M_PI / 2, 0.0, 1.5};
  EXPECT_EQ(as_acrobot(*book).accelerations(still, 0.3).ddtheta2,
            as_acrobot(*nips).accelerations(still, 0.3).ddtheta2);
}

TEST(Acrobot, EnergyIsConservedWithoutTorque) {
  auto env = make_acrobot(
      {{"dt", "0.005"}, {"max_vel1", "1e6"}, {"max_vel2", "1e6"}, {"max_episode_steps", "2000"}});
  auto& a = as_acrobot(*env);
  env->reset(0);
  set_state(*env, 2.0, -1.0, 0.5, 1.0);
  const double e0 = a.energy(a.state());
  double max_speed = 0, max_gap = 0;
  for (int t = 0; t < 2000; ++t) {
    step(*env, 0.0);
    max_gap = std::max(max_gap, std::abs(a.energy(a.state()) - e0));
    max_speed = std::max({max_speed, std::abs(a.state().dtheta1), std::abs(a.state().dtheta2)});
  }
  EXPECT_GT(max_speed, 3.0);  // a real, fast motion (chaotic at this energy)
  EXPECT_LT(max_gap, 1e-6);
}

// A torque held over a step does work tau * (change of theta2) and nothing else does work,
// so the energy changes by exactly that (up to the integrator's error).
TEST(Acrobot, ElbowTorqueDoesWorkTauTimesDeltaTheta2) {
  auto env = make_acrobot({{"dt", "0.002"}});
  const auto& a = as_acrobot(*env);
  Acrobot::State s{0.7, -0.4, 1.2, -2.0};
  for (double tau : {5.0, -3.0, 1.0}) {
    for (int t = 0; t < 200; ++t) {
      const Acrobot::State n = a.integrate(s, tau);
      EXPECT_NEAR(a.energy(n) - a.energy(s), tau * (n.theta2 - s.theta2), 1e-10);
      s = n;
    }
  }
}

TEST(Acrobot, SubstepsEqualSmallerSteps) {
  auto four = make_acrobot({{"substeps", "4"}});
  auto one = make_acrobot({{"dt", "0.0125"}});  // 0.05 / 4, exact in binary
  const Acrobot::State s{0.3, 1.1, -2.0, 3.0};
  Acrobot::State x = s;
  for (int i = 0; i < 4; ++i) x = as_acrobot(*one).integrate(x, 2.5);
  const Acrobot::State y = as_acrobot(*four).integrate(s, 2.5);
  EXPECT_DOUBLE_EQ(x.theta1, y.theta1);
  EXPECT_DOUBLE_EQ(x.theta2, y.theta2);
  EXPECT_DOUBLE_EQ(x.dtheta1, y.dtheta1);
  EXPECT_DOUBLE_EQ(x.dtheta2, y.dtheta2);
  EXPECT_NE(x.theta1, as_acrobot(*one).integrate(s, 2.5).theta1);
}

TEST(Acrobot, MirroredStateAndTorqueGiveTheMirroredTrajectory) {
  auto env = make_acrobot({});
  auto mirror = make_acrobot({});
  env->reset(0);
  mirror->reset(0);
  set_state(*env, 0.8, -1.3, 2.0, -0.7);
  set_state(*mirror, -0.8, 1.3, -2.0, 0.7);
  Rng rng(5);
  for (int t = 0; t < 300; ++t) {
    const double a = rng.uniform(-1.2, 1.2);
    step(*env, a);
    step(*mirror, -a);
    const auto s = env->physical_state(), m = mirror->physical_state();
    for (int i = 0; i < 4; ++i) ASSERT_NEAR(s[i], -m[i], 1e-12) << "step " << t << " value " << i;
  }
}

TEST(Acrobot, ThesisRewardAtUprightHangingAndHorizontal) {
  auto env = make_acrobot({});
  const auto& a = as_acrobot(*env);
  EXPECT_NEAR(a.thesis_reward({M_PI, 0, 0, 0}), 0.1, 1e-15);
  EXPECT_NEAR(a.thesis_reward({-M_PI, 0, 0, 0}), 0.1, 1e-15);
  EXPECT_NEAR(a.thesis_reward({0, 0, 0, 0}), -0.1, 1e-15);
  EXPECT_NEAR(a.thesis_reward({M_PI / 2, 0, 0, 0}), 0.0, 1e-15);
  EXPECT_NEAR(a.thesis_reward({-M_PI / 2, 0, 0, 0}), 0.0, 1e-15);
  EXPECT_NEAR(a.thesis_reward({M_PI / 2, M_PI / 2, 0, 0}), 0.05, 1e-15);  // link 2 up
  EXPECT_NEAR(a.thesis_reward({0, M_PI, 0, 0}), 0.0, 1e-15);  // folded: up and down cancel
}

TEST(Acrobot, StepRewardIsTheThesisRewardOfTheStateAfterTheStep) {
  // Without gravity and torque a still acrobot stays where it is.
  auto env = make_acrobot({{"g", "0"}});
  env->reset(0);
  set_state(*env, M_PI, 0, 0, 0);
  EXPECT_NEAR(step(*env, 0.0).reward, 0.1, 1e-15);
  set_state(*env, 0, 0, 0, 0);
  EXPECT_NEAR(step(*env, 0.0).reward, -0.1, 1e-15);
  // Moving: the reward belongs to the new state, not the old one.
  set_state(*env, M_PI / 2, 0, 1.0, 0);
  const StepResult r = step(*env, 0.0);
  EXPECT_NEAR(r.reward, as_acrobot(*env).thesis_reward(as_acrobot(*env).state()), 1e-15);
  EXPECT_GT(r.reward, 0.001);
}

TEST(Acrobot, VelocityLimitsHoldUnderSustainedMaximumTorque) {
  struct Case {
    std::unique_ptr<Env> env;
    double v1, v2;
  };
  const Overrides long_episodes{{"max_episode_steps", "3000"}};
  Case cases[] = {{make_acrobot(long_episodes), 5.0, 5.0},
                  // Gymnasium's own bounds (4 pi, 9 pi) are out of reach for torque 1: lower ones.
                  {make_acrobot_gymnasium({{"reward", "thesis"},
                                           {"max_episode_steps", "3000"},
                                           {"max_vel1", "2"},
                                           {"max_vel2", "3.5"}}),
                   2.0, 3.5}};
  for (auto& c : cases) {
    c.env->reset(3);
    double peak1 = 0, peak2 = 0;
    for (int t = 0; t < 3000; ++t) {
      // Full torque along dtheta2 pumps energy in as fast as the motor can; from step 1500
      // on the action is out of range (clipped to the same full torque).
      const double push = c.env->physical_state()[3] >= 0 ? 1.0 : -1.0;
      step(*c.env, t < 1500 ? push : 4.0 * push);
      const auto s = c.env->physical_state();
      ASSERT_LE(std::abs(s[2]), c.v1);
      ASSERT_LE(std::abs(s[3]), c.v2);
      peak1 = std::max(peak1, std::abs(s[2]));
      peak2 = std::max(peak2, std::abs(s[3]));
    }
    EXPECT_EQ(peak2, c.v2);  // the clips were active: both links reach their limits
    EXPECT_EQ(peak1, c.v1);
  }
}

TEST(Acrobot, OutOfRangeActionsActLikeTheBound) {
  auto a = make_acrobot({}), b = make_acrobot({});
  a->reset(9);
  b->reset(9);
  for (int t = 0; t < 50; ++t) {
    step(*a, t % 2 ? 4.0 : -2.5);
    step(*b, t % 2 ? 1.0 : -1.0);
  }
  EXPECT_EQ(a->physical_state(), b->physical_state());
}

TEST(AcrobotGymnasium, TerminatesWhenTheTipRisesAboveOneWithRewardZero) {
  auto env = make_acrobot_gymnasium({});
  env->reset(0);
  set_state(*env, 0, 0, 0, 0);
  StepResult r = step(*env, 0.0);
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(r.reward, -1.0);
  set_state(*env, M_PI, 0, 0, 0);  // upright: the tip at height 2
  r = step(*env, 0.0);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_EQ(r.reward, 0.0);
  EXPECT_THROW(step(*env, 0.0), Error);
  // Straight links: the tip is at -2 cos(theta1), above 1 from theta1 = 2 pi / 3 on.
  const auto& a = as_acrobot(*env);
  EXPECT_NEAR(a.tip_height({2.0, 0.0, 0, 0}), -2 * std::cos(2.0), 1e-15);
  EXPECT_TRUE(a.gymnasium_terminal({2 * M_PI / 3 + 0.01, 0.0, 0, 0}));
  EXPECT_FALSE(a.gymnasium_terminal({2 * M_PI / 3 - 0.01, 0.0, 0, 0}));
  EXPECT_TRUE(a.gymnasium_terminal({-2 * M_PI / 3 - 0.01, 0.0, 0, 0}));
  // Link 1 horizontal and link 2 straight up: the tip at height 1 is not above 1.
  EXPECT_FALSE(a.gymnasium_terminal({M_PI / 2, M_PI / 2 - 0.01, 0, 0}));
  EXPECT_TRUE(a.gymnasium_terminal({M_PI / 2 + 0.01, M_PI / 2, 0, 0}));
  // The same through step(): without gravity a still acrobot stays put.
  auto frozen = make_acrobot_gymnasium({{"g", "0"}});
  frozen->reset(0);
  for (double t1 : {2 * M_PI / 3 - 0.01, -2 * M_PI / 3 + 0.01, 0.0, 1.0}) {
    set_state(*frozen, t1, 0, 0, 0);
    EXPECT_FALSE(step(*frozen, 0.0).terminated) << t1;
  }
  for (double t1 : {2 * M_PI / 3 + 0.01, -2 * M_PI / 3 - 0.01, M_PI}) {
    set_state(*frozen, t1, 0, 0, 0);
    EXPECT_TRUE(step(*frozen, 0.0).terminated) << t1;
  }
}

TEST(AcrobotGymnasium, EpisodesEndByTheTimeLimitAt500WhenNotSolved) {
  auto env = make_acrobot_gymnasium({});
  env->reset(1);
  StepResult r;
  for (int t = 0; t < 500; ++t) {
    r = step(*env, 0.0);  // no torque: it never gets up
    ASSERT_FALSE(r.terminated);
    if (t < 499) {
      ASSERT_FALSE(r.truncated);
    }
  }
  EXPECT_TRUE(r.truncated);
}

TEST(Acrobot, ThesisEpisodesAreTruncatedNeverTerminated) {
  auto env = make_acrobot({});
  const auto limit = env->spec().max_episode_steps;
  EXPECT_EQ(limit, 500);
  env->reset(2);
  Rng rng(1);
  StepResult r;
  for (std::int64_t t = 1; t <= limit; ++t) {
    set_state(*env, M_PI, 0, 0, 0);  // even at the goal nothing terminates
    r = step(*env, rng.uniform(-1, 1));
    ASSERT_FALSE(r.terminated);
    ASSERT_EQ(r.truncated, t == limit);
  }
  EXPECT_THROW(step(*env, 0.0), Error);
}

// --- Controllability of the default thesis configuration. ----------------------------

TEST(AcrobotController, BalancesFromSmallPerturbationsOfUprightForAWholeEpisode) {
  auto env = make_acrobot({});
  const Controller controller = make_acrobot_controller(*env);
  Rng rng(11);
  double action[1];
  for (int k = 0; k < 10; ++k) {
    env->reset(k);
    set_state(*env, M_PI + rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02),
              rng.uniform(-0.02, 0.02), rng.uniform(-0.02, 0.02));
    double sum = 0, worst = 1;
    StepResult r;
    do {
      controller(*env, action);
      r = env->step(action);
      sum += r.reward;
      worst = std::min(worst, r.reward);
    } while (!r.done());
    EXPECT_TRUE(r.truncated);
    EXPECT_GT(sum / 500, 0.099) << "perturbation " << k;
    EXPECT_GT(worst, 0.095) << "perturbation " << k;
  }
}

TEST(AcrobotController, SwingsUpFromHangingAndBalancesWithinOneEpisode) {
  auto env = make_acrobot({});
  const Controller controller = make_acrobot_controller(*env);
  double action[1];
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    env->reset(seed);
    std::int64_t last_low = -1;  // last step whose reward shows it not balanced
    StepResult r;
    do {
      controller(*env, action);
      r = env->step(action);
      if (r.reward < 0.095) last_low = env->elapsed_steps();
    } while (!r.done());
    // Up and balanced for (at least) the last 40% of the episode.
    EXPECT_LT(last_low, 300) << "seed " << seed;
  }
}

TEST(AcrobotController, ReachesTheGymnasiumGoal) {
  auto env = make_acrobot_gymnasium({});
  const Controller controller = make_acrobot_controller(*env);
  double action[1];
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    env->reset(seed);
    StepResult r;
    do {
      controller(*env, action);
      ASSERT_GE(action[0], -1.0);
      ASSERT_LE(action[0], 1.0);
      r = env->step(action);
    } while (!r.done());
    EXPECT_TRUE(r.terminated) << "seed " << seed;
    EXPECT_LT(env->elapsed_steps(), 150) << "seed " << seed;
  }
}

TEST(AcrobotController, RefusesOtherEnvironments) {
  auto pendulum = make_pendulum({});
  EXPECT_THROW(make_acrobot_controller(*pendulum), Error);
}

// --- Contract, seeding, settings. ----------------------------------------------------

TEST(Acrobot, PassesTheEnvCheckerForBothPresets) {
  auto thesis = make_acrobot({});
  const CheckReport t = check_env(*thesis, {100'000, 1, 997});
  EXPECT_EQ(t.terminations, 0);
  EXPECT_EQ(t.episodes, 200);
  EXPECT_GE(t.min_reward, -0.1);
  EXPECT_LE(t.max_reward, 0.1);
  auto gym = make_acrobot_gymnasium({});
  const CheckReport g = check_env(*gym, {100'000, 2, 997});
  EXPECT_GE(g.min_reward, -1.0);
  EXPECT_LE(g.max_reward, 0.0);
  EXPECT_GT(g.episodes, 0);
}

TEST(Acrobot, ResetDrawsEachStateValueFromTheInitialRange) {
  auto env = make_acrobot({});
  std::vector<double> lo(4, 1), hi(4, -1);
  for (std::uint64_t seed = 0; seed < 300; ++seed) {
    env->reset(seed);
    const auto s = env->physical_state();
    for (int i = 0; i < 4; ++i) {
      lo[i] = std::min(lo[i], s[i]);
      hi[i] = std::max(hi[i], s[i]);
    }
  }
  for (int i = 0; i < 4; ++i) {
    EXPECT_GE(lo[i], -0.1) << i;
    EXPECT_LT(hi[i], 0.1) << i;
    EXPECT_LT(lo[i], -0.09) << i;  // each value uses the whole range
    EXPECT_GT(hi[i], 0.09) << i;
  }
}

std::vector<double> rollout(Env& env, std::uint64_t seed) {
  env.reset(seed);
  std::vector<double> out = env.physical_state();
  Rng rng(77);
  for (int t = 0; t < 100; ++t) {
    step(env, rng.uniform(-1, 1));
    const auto s = env.physical_state();
    out.insert(out.end(), s.begin(), s.end());
  }
  return out;
}

TEST(Acrobot, SameSeedSameTrajectoryDifferentSeedsDiffer) {
  auto a = make_acrobot({}), b = make_acrobot_gymnasium({{"reward", "thesis"}});
  const auto first = rollout(*a, 42);
  EXPECT_EQ(first, rollout(*a, 42));
  EXPECT_NE(first, rollout(*a, 43));
  // reset() without a seed continues the stream: a new start.
  a->reset(42);
  const auto s42 = a->physical_state();
  a->reset();
  EXPECT_NE(a->physical_state(), s42);
  EXPECT_EQ(rollout(*b, 5), rollout(*b, 5));
}

TEST(Acrobot, PresetsHaveTheirNamesAndConstants) {
  auto thesis = make_env("acrobot");
  auto gym = make_env("acrobot-gymnasium");
  EXPECT_EQ(thesis->spec().name, "acrobot");
  EXPECT_EQ(gym->spec().name, "acrobot-gymnasium");
  const auto& tc = as_acrobot(*thesis).config();
  EXPECT_EQ(tc.torque_scale, 5.0);
  EXPECT_EQ(tc.max_vel1, 5.0);
  EXPECT_EQ(tc.max_vel2, 5.0);
  EXPECT_EQ(tc.reward, "thesis");
  const auto& gc = as_acrobot(*gym).config();
  EXPECT_EQ(gc.dt, 0.2);
  EXPECT_EQ(gc.substeps, 1);
  EXPECT_EQ(gc.torque_scale, 1.0);
  EXPECT_EQ(gc.max_vel1, 4 * M_PI);
  EXPECT_EQ(gc.max_vel2, 9 * M_PI);
  EXPECT_EQ(gc.reward, "gymnasium");
  EXPECT_EQ(gc.dynamics, "book");
  EXPECT_EQ(gym->spec().config["dt"], 0.2);
  // Observation bounds: the velocity limits, rounded up to a float (observations are float).
  const double high = gym->spec().observation.high[5];
  EXPECT_GE(high, 9 * M_PI);
  EXPECT_LT(high, 9 * M_PI + 1e-5);
  EXPECT_EQ(static_cast<double>(static_cast<float>(high)), high);
  EXPECT_EQ(thesis->spec().observation.high[4], 5.0);
  EXPECT_EQ(thesis->spec().observation.low[0], -1.0);
  EXPECT_EQ(make_acrobot({{"dt", "0.02"}})->spec().config["dt"], 0.02);
}

TEST(Acrobot, BadSettingsAreErrors) {
  EXPECT_THROW(make_acrobot({{"no_such_setting", "1"}}), Error);
  EXPECT_THROW(make_acrobot({{"dt", "0"}}), Error);
  EXPECT_THROW(make_acrobot({{"dt", "-0.05"}}), Error);
  EXPECT_THROW(make_acrobot({{"substeps", "0"}}), Error);
  EXPECT_THROW(make_acrobot({{"m1", "0"}}), Error);
  EXPECT_THROW(make_acrobot({{"I2", "nan"}}), Error);
  EXPECT_THROW(make_acrobot({{"init_range", "4"}}), Error);
  EXPECT_THROW(make_acrobot_gymnasium({{"reward", "sparse"}}), Error);
  EXPECT_THROW(make_acrobot_gymnasium({{"dynamics", "java"}}), Error);
  EXPECT_THROW(make_acrobot({{"max_episode_steps", "0"}}), Error);
  EXPECT_NO_THROW(make_acrobot_gymnasium({{"dynamics", "nips"}, {"reward", "thesis"}}));
}

TEST(Acrobot, WrapMatchesGymnasium) {
  EXPECT_EQ(Acrobot::wrap_angle(M_PI), M_PI);  // the bounds are inside
  EXPECT_EQ(Acrobot::wrap_angle(-M_PI), -M_PI);
  EXPECT_EQ(Acrobot::wrap_angle(0.5), 0.5);
  EXPECT_NEAR(Acrobot::wrap_angle(1.5 * M_PI), -0.5 * M_PI, 1e-15);
  EXPECT_NEAR(Acrobot::wrap_angle(-5.5 * M_PI), 0.5 * M_PI, 1e-14);
  const double far = Acrobot::wrap_angle(1e9);
  EXPECT_LE(std::abs(far), M_PI);
  EXPECT_NEAR(std::sin(far), std::sin(1e9), 1e-6);
}

// --- Pictures. -----------------------------------------------------------------------

struct Frame {
  std::vector<std::uint8_t> px = std::vector<std::uint8_t>(kPixelCount);
  std::uint8_t at(double x, double y) const {  // pixel containing (x, y)
    return px[static_cast<int>(y) * kPixelSize + static_cast<int>(x)];
  }
};

Frame frame_of(Env& env, double t1, double t2) {
  env.reset(0);
  set_state(env, t1, t2, 0, 0);
  Frame f;
  env.render_gray(f.px);
  return f;
}

// 84x84: pivot at (42, 42), 0.46 * 84 / 2 = 19.32 px per metre, y down.
TEST(AcrobotRender, LinksAndTheActuatedJointAreWhereThePoseSays) {
  auto env = make_acrobot({});
  const double c = 42, unit = 0.46 * 84 / 2;
  {
    const Frame f = frame_of(*env, 0, 0);     // hanging straight down
    EXPECT_EQ(f.at(c, c + 0.5 * unit), 200);  // middle of link 1
    EXPECT_EQ(f.at(c, c + 1.6 * unit), 200);  // middle of link 2
    EXPECT_EQ(f.at(c, c + unit), 100);        // the elbow
    EXPECT_EQ(f.at(c, c - 0.5 * unit), 0);    // nothing above the pivot
    EXPECT_EQ(f.at(c + 0.5 * unit, c + 0.5 * unit), 0);
  }
  {
    const Frame f = frame_of(*env, M_PI / 2, -M_PI / 2);  // link 1 right, link 2 down
    EXPECT_EQ(f.at(c + 0.5 * unit, c), 200);
    EXPECT_EQ(f.at(c - 0.5 * unit, c), 0);
    EXPECT_EQ(f.at(c + unit, c), 100);
    EXPECT_EQ(f.at(c + unit, c + 0.6 * unit), 200);  // link 2 hangs from the elbow
    EXPECT_EQ(f.at(c + unit, c - 0.6 * unit), 0);
  }
}

TEST(AcrobotRender, TheJointGrayLevelMarksOnlyTheElbow) {
  auto env = make_acrobot({});
  const double c = 42, unit = 0.46 * 84 / 2;
  for (double t1 : {0.0, 1.0, 2.5, -2.0}) {
    const Frame f = frame_of(*env, t1, 0.7);
    const double jx = c + unit * std::sin(t1), jy = c + unit * std::cos(t1);
    int joint_pixels = 0;
    for (int y = 0; y < kPixelSize; ++y)
      for (int x = 0; x < kPixelSize; ++x) {
        const std::uint8_t v = f.px[y * kPixelSize + x];
        ASSERT_TRUE(v == 0 || v == 100 || v == 200) << int(v);
        if (v == 100) {
          ++joint_pixels;
          EXPECT_LT(std::hypot(x + 0.5 - jx, y + 0.5 - jy), 4.5);
        }
      }
    EXPECT_GE(joint_pixels, 20) << "theta1 " << t1;  // a disc of radius 3.8 px
  }
}

TEST(AcrobotRender, ColourFrameShowsTheActuatedJointAsARedVertex) {
  auto env = make_acrobot({});
  env->reset(0);
  set_state(*env, 0, 0, 0, 0);
  const render::RgbImage img = env->render_rgb();
  ASSERT_EQ(img.width, 336);
  ASSERT_EQ(img.height, 336);
  const double unit = 0.46 * 336 / 2;
  const render::Rgb joint = img.at(168, static_cast<int>(168 + unit));
  EXPECT_GT(joint.r, 200);
  EXPECT_LT(joint.g, 60);
  EXPECT_EQ(img.at(168, static_cast<int>(168 + 0.5 * unit)), (render::Rgb{40, 40, 48}));
  EXPECT_EQ(img.at(10, 10), (render::Rgb{255, 255, 255}));
}

}  // namespace
}  // namespace cdacn::env
