// The four actor update rules (thesis section VII.A-D) on a hand-computed batch:
//   q_a = [2, 1, 3], q_pi = [1, 1, 1]          -> rows 0 and 2 beat the policy, row 1 does not
//   a   = [[.5,-.5], [.2,.2], [.3,.1]], pi = [[0,0], [0,0], [.3,.2]]
//   d = a - pi = [[.5,-.5], [.2,.2], [0,-.1]]
#include <gtest/gtest.h>

#include <cmath>

#include "agent/actor_rules.hpp"
#include "core/error.hpp"

namespace cdacn::agent {
namespace {

using torch::indexing::Slice;

torch::Tensor T(std::vector<float> v, std::int64_t rows, std::int64_t cols) {
  return torch::tensor(v).reshape({rows, cols});
}

struct Batch {
  torch::Tensor q_a = T({2, 1, 3}, 3, 1);
  torch::Tensor q_pi = T({1, 1, 1}, 3, 1);
  torch::Tensor a = T({.5f, -.5f, .2f, .2f, .3f, .1f}, 3, 2);
  torch::Tensor pi = T({0, 0, 0, 0, .3f, .2f}, 3, 2);
  torch::Tensor dq_da = T({7, 8, 9, 10, 11, 12}, 3, 2);
  torch::Tensor delta_c = T({1, -1, .5f}, 3, 1);
};

void expect_tensor(const torch::Tensor& got, std::vector<float> want, float tol = 1e-5f) {
  ASSERT_EQ(got.numel(), static_cast<std::int64_t>(want.size()));
  const auto g = got.contiguous().to(torch::kFloat32);
  for (std::size_t i = 0; i < want.size(); ++i)
    EXPECT_NEAR(g.view(-1)[i].item<float>(), want[i], tol) << "element " << i;
  EXPECT_TRUE(torch::isfinite(got).all().item<bool>());
}

TEST(ActorRules, SampleIsTheSecantSlopeWhereTheSampleIsBetter) {
  Batch b;
  // row 0: 1/.5, 1/-.5; row 1: not better -> 0; row 2: d0 = 0 -> 0 (guard), 2/-.1 = -20.
  expect_tensor(delta_sample(b.q_a, b.q_pi, b.a, b.pi, 1e-2), {2, -2, 0, 0, 0, -20}, 1e-4f);
}

TEST(ActorRules, SampleGuardBoundsTheSlope) {
  Batch b;
  // min_step .2: |d| = .1 counts as .2 (sign kept) -> 2 / -.2 = -10; |d| = .5 unchanged.
  expect_tensor(delta_sample(b.q_a, b.q_pi, b.a, b.pi, 0.2), {2, -2, 0, 0, 0, -10}, 1e-4f);
  // Equal Q values: the indicator is strict, so nothing moves.
  expect_tensor(delta_sample(b.q_pi, b.q_pi, b.a, b.pi, 1e-2), {0, 0, 0, 0, 0, 0});
  // The replayed action equal to the policy's: 0, not NaN.
  expect_tensor(delta_sample(b.q_a, b.q_pi, b.pi, b.pi, 1e-2), {0, 0, 0, 0, 0, 0});
}

TEST(ActorRules, TdMovesTowardTheSampleByTheTdErrorOnlyWhenPositive) {
  Batch b;
  const float r = 1.0f / std::sqrt(2.0f);
  // row 0: 1 * [.5, -.5] / |.7071|; row 1: deltaC < 0 -> 0; row 2: .5 * [0, -.1] / .1.
  expect_tensor(delta_td(b.delta_c, b.a, b.pi, 1e-6), {r, -r, 0, 0, 0, -.5f});
  // ||d|| = 0 (sample = policy): 0, not NaN.
  expect_tensor(delta_td(b.delta_c, b.pi, b.pi, 1e-6), {0, 0, 0, 0, 0, 0});
  // Its magnitude is |deltaC| whatever the distance.
  const auto far = delta_td(b.delta_c, b.a * 3, b.pi * 3, 1e-6);
  EXPECT_NEAR(far.index({0}).norm().item<float>(), 1.0f, 1e-5f);
}

TEST(ActorRules, GradientPassesDqDaThrough) {
  Batch b;
  expect_tensor(delta_gradient(b.dq_da), {7, 8, 9, 10, 11, 12});
}

TEST(ActorRules, HybridChoosesSampleOrGradientPerSample) {
  Batch b;
  // rows 0 and 2: the S values; row 1 (q_a == q_pi): the gradient row [9, 10].
  expect_tensor(delta_hybrid(b.q_a, b.q_pi, b.dq_da, b.a, b.pi, 1e-2), {2, -2, 9, 10, 0, -20},
                1e-4f);
}

// The share of samples the critic rates above the policy: rows 0 and 2 of 3 (row 1 ties, and
// the comparison is strict, as in S's and H's indicator).
TEST(ActorRules, BetterSampleShareCountsStrictlyBetterRows) {
  Batch b;
  EXPECT_DOUBLE_EQ(better_sample_share(b.q_a, b.q_pi), 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(better_sample_share(b.q_pi, b.q_pi), 0.0);
  EXPECT_DOUBLE_EQ(better_sample_share(b.q_a + 5, b.q_pi), 1.0);
  // It is H's split: the rows that took S's direction are the better ones.
  const auto h = delta_hybrid(b.q_a, b.q_pi, b.dq_da, b.a, b.pi, 1e-2);
  const auto took_gradient = (h == b.dq_da).all(1).to(torch::kFloat64).mean().item<double>();
  EXPECT_DOUBLE_EQ(better_sample_share(b.q_a, b.q_pi), 1.0 - took_gradient);
  // TD never evaluates Q(s, pi): nothing to count.
  EXPECT_TRUE(std::isnan(better_sample_share(b.q_a, torch::Tensor())));
  EXPECT_THROW(better_sample_share(b.q_a, T({1, 1}, 2, 1)), Error);
}

// The float32 loop and the tensor path (other dtypes, strided views) give the same share,
// to the bit, on a batch with ties and NaNs (a NaN is never better, nor beaten).
TEST(ActorRules, BetterSampleShareIsTheSameOnEveryPath) {
  torch::manual_seed(3);
  auto q_a = torch::randint(0, 4, {64, 1}).to(torch::kFloat32);
  auto q_pi = torch::randint(0, 4, {64, 1}).to(torch::kFloat32);
  q_a[5][0] = NAN;
  q_pi[9][0] = NAN;
  const double want = (q_a > q_pi).to(torch::kFloat64).mean().item<double>();
  EXPECT_GT(want, 0.0);
  EXPECT_LT(want, 1.0);
  EXPECT_EQ(better_sample_share(q_a, q_pi), want);
  EXPECT_EQ(better_sample_share(q_a.to(torch::kFloat64), q_pi.to(torch::kFloat64)), want);
  const auto wide_a = torch::stack({q_a, q_a}, 1).select(1, 0);  // a strided [64, 1] view
  ASSERT_FALSE(wide_a.is_contiguous());
  EXPECT_EQ(better_sample_share(wide_a, q_pi), want);
  // Three of four rows by hand: 2 > 1, 1 = 1 (not better), 5 > 0, 0 > -1.
  EXPECT_EQ(better_sample_share(T({2, 1, 5, 0}, 4, 1), T({1, 1, 0, -1}, 4, 1)), 0.75);
}

TEST(ActorRules, DispatchAndNames) {
  Batch b;
  RuleInputs in{b.q_a, b.q_pi, b.dq_da, b.delta_c, b.a, b.pi};
  RuleGuards g;
  EXPECT_TRUE(torch::equal(actor_direction(ActorRule::Gradient, in, g), b.dq_da));
  EXPECT_TRUE(torch::allclose(actor_direction(ActorRule::Sample, in, g),
                              delta_sample(b.q_a, b.q_pi, b.a, b.pi, g.secant_min_step)));
  EXPECT_TRUE(torch::allclose(actor_direction(ActorRule::TemporalDifference, in, g),
                              delta_td(b.delta_c, b.a, b.pi, g.td_min_norm)));
  for (const char* n : {"S", "TD", "G", "H"}) EXPECT_EQ(to_string(parse_actor_rule(n)), n);
  EXPECT_THROW(parse_actor_rule("X"), Error);
  EXPECT_THROW(parse_actor_rule("g"), Error);
  EXPECT_TRUE(needs_action_gradient(ActorRule::Hybrid));
  EXPECT_FALSE(needs_action_gradient(ActorRule::TemporalDifference));
}

}  // namespace
}  // namespace cdacn::agent
