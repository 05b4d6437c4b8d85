// Behaviour-policy exploration (agent/exploration.hpp): the OU process's mean reversion and
// stationary variance, Gaussian noise clipping, the random warm-up and the epsilon coin.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "agent/exploration.hpp"
#include "core/error.hpp"

namespace cdacn::agent {
namespace {

TEST(OrnsteinUhlenbeck, RevertsToZeroAtTheRateThetaDt) {
  // E[x_k | x_0] = x_0 (1 - theta dt)^k; with theta 0.15, dt 1: 0.85^5 = 0.4437 from x_0 = 1.
  OrnsteinUhlenbeck ou(1, 0.15, 0.2, 1.0);
  Rng rng(7);
  const int n = 20'000;
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const double one = 1.0;
    ou.set_state({&one, 1});
    double x = 0;
    for (int k = 0; k < 5; ++k) x = ou.sample(rng)[0];
    sum += x;
  }
  // Var[x_5 | x_0] = sigma^2 (1 - 0.85^10) / (1 - 0.85^2) = 0.1159; 4 standard errors.
  EXPECT_NEAR(sum / n, std::pow(0.85, 5), 4 * std::sqrt(0.1159 / n));
}

TEST(OrnsteinUhlenbeck, StationaryVarianceAndReset) {
  // Stationary variance sigma^2 dt / (1 - (1 - theta dt)^2) = 0.04 * 0.5 / (1 - 0.925^2).
  OrnsteinUhlenbeck ou(2, 0.15, 0.2, 0.5);
  Rng rng(3);
  for (int i = 0; i < 1000; ++i) ou.sample(rng);  // burn in
  double sum = 0, sq = 0;
  const int n = 200'000;
  for (int i = 0; i < n; ++i) {
    const double x = ou.sample(rng)[1];
    sum += x;
    sq += x * x;
  }
  const double expected = 0.04 * 0.5 / (1 - 0.925 * 0.925);
  EXPECT_NEAR(sq / n - (sum / n) * (sum / n), expected, 0.05 * expected);
  EXPECT_NEAR(sum / n, 0.0, 0.03);
  ou.reset();
  EXPECT_EQ(ou.state(), (std::vector<double>{0.0, 0.0}));
  const std::vector<double> wrong{1, 2, 3};
  EXPECT_THROW(ou.set_state(wrong), Error);
  EXPECT_THROW(OrnsteinUhlenbeck(1, -0.1, 0.2, 1.0), Error);
  EXPECT_THROW(OrnsteinUhlenbeck(1, 0.15, 0.2, 0.0), Error);
}

TEST(Explorer, RandomWarmUpThenTheConfiguredNoise) {
  ExplorationConfig c;
  c.kind = Exploration::Gaussian;
  c.sigma = 0.5;
  c.random_steps = 3;
  Explorer ex(c, 1);
  Rng rng(1);
  std::vector<double> a(1);
  const std::vector<double> greedy{0.8};
  for (int t = 0; t < 3; ++t) EXPECT_FALSE(ex.needs_policy(t, 0.0, rng));  // warm-up: uniform
  // After the warm-up Gaussian noise around pi(s), clipped to [-1, 1]: mean of the clipped
  // N(0.8, 0.25) and every value in range.
  double sum = 0;
  const int n = 50'000;
  int clipped = 0;
  for (int t = 3; t < 3 + n; ++t) {
    ASSERT_TRUE(ex.needs_policy(t, 1.0, rng));  // epsilon is ignored outside epsilon mode
    ex.act(greedy, rng, a);
    ASSERT_GE(a[0], -1.0);
    ASSERT_LE(a[0], 1.0);
    clipped += a[0] == 1.0;
    sum += a[0];
  }
  // P(N(0.8, 0.5^2) > 1) = P(Z > 0.4) = 0.3446.
  EXPECT_NEAR(static_cast<double>(clipped) / n, 0.3446, 0.01);
  EXPECT_LT(sum / n, 0.8);  // clipping at 1 pulls the mean below pi(s)
}

TEST(Explorer, EpsilonCoinAndUniformActions) {
  ExplorationConfig c;  // epsilon
  Explorer ex(c, 2);
  Rng rng(5);
  std::vector<double> a(2);
  const std::vector<double> greedy{0.25, -0.5};
  ASSERT_TRUE(ex.needs_policy(0, 0.0, rng));
  ex.act(greedy, rng, a);
  EXPECT_EQ(a, greedy);  // no noise in epsilon mode
  int policy = 0;
  for (int t = 0; t < 10'000; ++t) policy += ex.needs_policy(t, 0.3, rng);
  EXPECT_NEAR(policy / 10'000.0, 0.7, 0.02);
  ASSERT_FALSE(ex.needs_policy(0, 1.0, rng));
  ex.act({}, rng, a);  // uniform: no greedy action needed
  EXPECT_TRUE(a[0] >= -1 && a[0] < 1 && a[1] >= -1 && a[1] < 1);
  EXPECT_EQ(parse_exploration("ou"), Exploration::OrnsteinUhlenbeck);
  EXPECT_THROW(parse_exploration("boltzmann"), Error);
}

TEST(Explorer, OuNoiseIsAddedAndResetsPerEpisode) {
  ExplorationConfig c;
  c.kind = Exploration::OrnsteinUhlenbeck;
  c.sigma = 0.2;
  Explorer ex(c, 1);
  Rng rng(9), twin(9);
  OrnsteinUhlenbeck reference(1, 0.15, 0.2, 1.0);
  std::vector<double> a(1);
  const std::vector<double> greedy{0.1};
  for (int t = 0; t < 20; ++t) {
    ASSERT_TRUE(ex.needs_policy(t, 0.0, rng));
    ex.act(greedy, rng, a);
    const double x = reference.sample(twin)[0];
    EXPECT_DOUBLE_EQ(a[0], std::clamp(0.1 + x, -1.0, 1.0));
  }
  ex.episode_start();
  EXPECT_EQ(ex.ou().state()[0], 0.0);
}

}  // namespace
}  // namespace cdacn::agent
