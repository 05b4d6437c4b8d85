// Pendulum: Gymnasium's Pendulum-v1, checked against values derived by hand from its equations:
//   u = 2a,  r = -(norm(th)^2 + 0.1 thdot^2 + 0.001 u^2)   (pre-step state)
//   thdot' = clip(thdot + (3 g / (2 l) sin th + 3 / (m l^2) u) dt, -8, 8),  th' = th + thdot' dt
#include <gtest/gtest.h>

#include <cmath>

#include "core/error.hpp"
#include "env/env_checker.hpp"
#include "env/pendulum/pendulum.hpp"
#include "env/registry.hpp"

namespace cdacn::env {
namespace {

TEST(AngleNormalize, MatchesPythonModulo) {
  EXPECT_DOUBLE_EQ(angle_normalize(0.0), 0.0);
  EXPECT_DOUBLE_EQ(angle_normalize(M_PI), -M_PI);   // (2 pi % 2 pi) - pi
  EXPECT_DOUBLE_EQ(angle_normalize(-M_PI), -M_PI);  // (0 % 2 pi) - pi
  EXPECT_DOUBLE_EQ(angle_normalize(1.5 * M_PI), -0.5 * M_PI);
  EXPECT_NEAR(angle_normalize(-7.0), -7.0 + 2 * M_PI, 1e-15);
  EXPECT_NEAR(angle_normalize(20.0), 20.0 - 6 * M_PI, 1e-14);
}

TEST(Pendulum, FirstStepsByHand) {
  auto env = make_env("pendulum");
  env->reset(0);
  env->set_physical_state(std::vector<double>{M_PI / 2, 0.0});
  // a = 0.5 -> u = 1: thdot' = (15 * 1 + 3 * 1) * 0.05 = 0.9, th' = pi/2 + 0.045.
  auto r = env->step(std::vector<double>{0.5});
  EXPECT_DOUBLE_EQ(r.reward, -(M_PI * M_PI / 4 + 0.001));
  auto s = env->physical_state();
  EXPECT_DOUBLE_EQ(s[1], 0.9);
  EXPECT_DOUBLE_EQ(s[0], M_PI / 2 + 0.045);
  // a = 2 is clipped to 1 -> u = 2.
  r = env->step(std::vector<double>{2.0});
  const double th = M_PI / 2 + 0.045;
  EXPECT_DOUBLE_EQ(r.reward, -(th * th + 0.1 * 0.81 + 0.004));
  const double w = 0.9 + (15 * std::sin(th) + 6) * 0.05;
  s = env->physical_state();
  EXPECT_DOUBLE_EQ(s[1], w);
  EXPECT_DOUBLE_EQ(s[0], th + w * 0.05);
  std::vector<float> obs(3);
  env->observe(obs);
  EXPECT_FLOAT_EQ(obs[0], static_cast<float>(std::cos(th + w * 0.05)));
  EXPECT_FLOAT_EQ(obs[1], static_cast<float>(std::sin(th + w * 0.05)));
  EXPECT_FLOAT_EQ(obs[2], static_cast<float>(w));
}

TEST(Pendulum, SpeedLimitAndUnwrappedAngle) {
  auto env = make_env("pendulum");
  env->reset(0);
  env->set_physical_state(std::vector<double>{M_PI / 2, 7.9});
  env->step(std::vector<double>{1.0});
  auto s = env->physical_state();
  EXPECT_DOUBLE_EQ(s[1], 8.0);  // 7.9 + 0.9 clipped
  EXPECT_DOUBLE_EQ(s[0], M_PI / 2 + 0.4);
  // Gymnasium does not wrap theta in the state; only the reward normalises it.
  env->set_physical_state(std::vector<double>{3.1, 8.0});
  env->step(std::vector<double>{0.0});
  EXPECT_GT(env->physical_state()[0], M_PI);
}

TEST(Pendulum, RewardIsZeroOnlyUprightAndStill) {
  EXPECT_EQ(Pendulum::reward(0, 0, 0), 0.0);
  EXPECT_EQ(Pendulum::reward(2 * M_PI, 0, 0), 0.0);
  EXPECT_DOUBLE_EQ(Pendulum::reward(M_PI, 8, 2), -(M_PI * M_PI + 6.4 + 0.004));  // the minimum
}

TEST(Pendulum, TwoHundredStepTimeLimitTruncates) {
  auto env = make_env("pendulum");
  env->reset(1);
  StepResult r;
  int steps = 0;
  do {
    r = env->step(std::vector<double>{0.0});
    ++steps;
  } while (!r.done());
  EXPECT_EQ(steps, 200);
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
}

TEST(Pendulum, ResetDrawsFromGymnasiumRanges) {
  auto env = make_env("pendulum");
  double max_th = 0, max_w = 0;
  for (std::uint64_t seed = 0; seed < 2000; ++seed) {
    env->reset(seed);
    const auto s = env->physical_state();
    ASSERT_LE(std::abs(s[0]), M_PI);
    ASSERT_LE(std::abs(s[1]), 1.0);
    max_th = std::max(max_th, std::abs(s[0]));
    max_w = std::max(max_w, std::abs(s[1]));
  }
  EXPECT_GT(max_th, 3.1);
  EXPECT_GT(max_w, 0.99);
}

TEST(Pendulum, SettingsApplyAndAreValidated) {
  auto env = make_env("pendulum", {{"g", "0"}, {"max_episode_steps", "7"}});
  EXPECT_EQ(env->spec().max_episode_steps, 7);
  EXPECT_EQ(env->spec().config["g"], 0.0);
  env->reset(0);
  env->set_physical_state(std::vector<double>{1.0, 0.0});
  env->step(std::vector<double>{0.0});
  EXPECT_EQ(env->physical_state(), (std::vector<double>{1.0, 0.0}));  // no gravity, no torque
  EXPECT_THROW(make_env("pendulum", {{"gravity", "1"}}), Error);
  EXPECT_THROW(make_env("pendulum", {{"dt", "-1"}}), Error);
  EXPECT_THROW(make_env("pendulum", {{"dt", "nan"}}), Error);
}

TEST(Pendulum, PassesTheEnvChecker) {
  auto env = make_env("pendulum");
  const auto rep = check_env(*env, {.steps = 100'000, .seed = 0, .render_every = 97});
  EXPECT_EQ(rep.episodes, 500);
  EXPECT_GE(rep.min_reward, -(M_PI * M_PI + 6.4 + 0.004));
  EXPECT_LE(rep.max_reward, 0.0);
}

TEST(Pendulum, ScriptedControllerSwingsUpAndHolds) {
  auto env = make_env("pendulum");
  auto ctrl = env_info("pendulum").make_controller(*env);
  double worst = 0;
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    env->reset(seed);
    double ret = 0;
    StepResult r;
    std::vector<double> a(1);
    do {
      ctrl(*env, a);
      r = env->step(a);
      ret += r.reward;
    } while (!r.done());
    worst = std::min(worst, ret);
    EXPECT_LT(std::abs(angle_normalize(env->physical_state()[0])), 0.1) << "seed " << seed;
  }
  // Published good Pendulum-v1 returns are about -150; a swing-up from hanging costs ~-400.
  EXPECT_GT(worst, -600.0);
}

TEST(Pendulum, GrayFrameShowsTheRodPointingUp) {
  auto env = make_env("pendulum");
  env->reset(0);
  env->set_physical_state(std::vector<double>{0.0, 0.0});
  std::vector<std::uint8_t> px(kPixelCount);
  env->render_gray(px);
  EXPECT_EQ(px[20 * kPixelSize + 42], 200);  // above the pivot: rod
  EXPECT_EQ(px[70 * kPixelSize + 42], 0);    // below the pivot: background
  env->set_physical_state(std::vector<double>{M_PI, 0.0});
  env->render_gray(px);
  EXPECT_EQ(px[20 * kPixelSize + 42], 0);
  EXPECT_EQ(px[70 * kPixelSize + 42], 200);
}

}  // namespace
}  // namespace cdacn::env
