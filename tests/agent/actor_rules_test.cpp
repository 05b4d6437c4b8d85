// The four actor update rules (thesis section VII.A-D) on a hand-computed batch:
//   q_a = [2, 1, 3], q_pi = [1, 1, 1]          -> rows 0 and 2 beat the policy, row 1 does not
//   a   = [[.5,-.5], [.2,.2], [.3,.1]], pi = [[0,0], [0,0], [.3,.2]]
//   d = a - pi = [[.5,-.5], [.2,.2], [0,-.1]]
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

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

// Bit patterns equal, or both NaN (torch::equal fails on NaN, and -0 == +0 would pass).
void expect_same_bits(const torch::Tensor& got, const torch::Tensor& want) {
  ASSERT_EQ(got.sizes(), want.sizes());
  const auto g = got.contiguous(), w = want.contiguous();
  const float* x = g.data_ptr<float>();
  const float* y = w.data_ptr<float>();
  int differ = 0;
  for (std::int64_t i = 0; i < g.numel(); ++i) {
    if (std::isnan(x[i]) && std::isnan(y[i])) continue;
    if (std::memcmp(&x[i], &y[i], sizeof(float)) != 0 && ++differ <= 5)
      ADD_FAILURE() << "element " << i << ": " << x[i] << " (loops) vs " << y[i] << " (tensor ops)";
  }
  EXPECT_EQ(differ, 0);
}

// Rows drawn from ordinary values and the ones each rule's guards are about: d = a - pi of 0,
// -0, around the secant's min_step and TD's min_norm, tiny and huge; equal, infinite and NaN
// Q values; deltaC of both signs and zero.
RuleInputs hard_inputs(std::int64_t rows, std::int64_t cols) {
  const float step = 1e-2f, norm = 1e-6f;
  const std::vector<float> d_values = {0.0f,
                                       -0.0f,
                                       step,
                                       -step,
                                       std::nextafter(step, 0.0f),
                                       std::nextafter(step, 1.0f),
                                       norm,
                                       -norm,
                                       std::nextafter(norm, 0.0f),
                                       std::nextafter(norm, 1.0f),
                                       1e-30f,
                                       -1e-30f,
                                       3e19f,
                                       0.25f,
                                       -1.5f,
                                       NAN,
                                       INFINITY};
  const std::vector<float> q_values = {-INFINITY, -1.0f, -0.0f, 0.0f, 0.5f, 1.0f, INFINITY, NAN};
  torch::manual_seed(11);
  RuleInputs in;
  in.q_a = torch::randn({rows, 1});
  in.q_pi = torch::randn({rows, 1});
  in.delta_c = torch::randn({rows, 1});
  in.pi = torch::rand({rows, cols}) * 2 - 1;
  in.a = torch::rand({rows, cols}) * 2 - 1;
  in.dq_da = torch::randn({rows, cols});
  const auto pick = [](const std::vector<float>& from, std::int64_t i) {
    return from[static_cast<std::size_t>(i) % from.size()];
  };
  float* q_a = in.q_a.data_ptr<float>();
  float* q_pi = in.q_pi.data_ptr<float>();
  float* dc = in.delta_c.data_ptr<float>();
  float* a = in.a.data_ptr<float>();
  float* pi = in.pi.data_ptr<float>();
  for (std::int64_t i = 0; i < rows; ++i) {
    if (i % 3 == 0) q_a[i] = pick(q_values, i / 3);
    if (i % 5 == 0) q_pi[i] = pick(q_values, i / 5 + 2);
    if (i % 4 == 0) q_pi[i] = q_a[i];  // ties
    if (i % 7 == 0) dc[i] = pick({0.0f, -0.0f, -1.0f, 1e-30f, INFINITY, NAN}, i / 7);
    for (std::int64_t j = 0; j < cols; ++j)
      if ((i + j) % 2 == 0) {  // d exactly one of the listed values (pi = 0 or -0)
        pi[i * cols + j] = (i / 2) % 2 ? 0.0f : -0.0f;
        a[i * cols + j] = pick(d_values, i / 2 + j);
      }
  }
  return in;
}

// actor_direction's loops against the equations' tensor ops: the same bits on the learners'
// inputs, and where they do not apply (a strided view, float64, TD with more than one action
// dimension) the tensor ops themselves.
TEST(ActorRules, DirectionLoopsGiveTheTensorOpsBitForBit) {
  const RuleGuards g;
  for (const std::int64_t cols : {1, 3}) {
    SCOPED_TRACE("action dimensions " + std::to_string(cols));
    const RuleInputs in = hard_inputs(2000, cols);
    const auto sample = delta_sample(in.q_a, in.q_pi, in.a, in.pi, g.secant_min_step);
    const auto hybrid = delta_hybrid(in.q_a, in.q_pi, in.dq_da, in.a, in.pi, g.secant_min_step);
    const auto td = delta_td(in.delta_c, in.a, in.pi, g.td_min_norm);
    EXPECT_TRUE(direction_runs_as_loops(ActorRule::Sample, in));
    EXPECT_TRUE(direction_runs_as_loops(ActorRule::Hybrid, in));
    EXPECT_EQ(direction_runs_as_loops(ActorRule::TemporalDifference, in), cols == 1);
    EXPECT_FALSE(direction_runs_as_loops(ActorRule::Gradient, in));
    // The inputs reach every branch: NaN, 0 and finite non-zero directions all occur.
    EXPECT_TRUE(torch::isnan(sample).any().item<bool>());
    EXPECT_TRUE((sample == 0).any().item<bool>());
    EXPECT_TRUE((torch::isfinite(td) & (td != 0)).any().item<bool>());
    expect_same_bits(actor_direction(ActorRule::Sample, in, g), sample);
    expect_same_bits(actor_direction(ActorRule::Hybrid, in, g), hybrid);
    expect_same_bits(actor_direction(ActorRule::TemporalDifference, in, g), td);
    // Guards other than the defaults reach the loops too.
    const RuleGuards wide{0.3, 0.1};
    expect_same_bits(actor_direction(ActorRule::Sample, in, wide),
                     delta_sample(in.q_a, in.q_pi, in.a, in.pi, 0.3));
    if (cols == 1)
      expect_same_bits(actor_direction(ActorRule::TemporalDifference, in, wide),
                       delta_td(in.delta_c, in.a, in.pi, 0.1));
    // Off the loops: the same values by the tensor ops.
    RuleInputs strided = in;
    strided.a = torch::stack({in.a, in.a}, 2).select(2, 0);
    ASSERT_FALSE(strided.a.is_contiguous());
    EXPECT_FALSE(direction_runs_as_loops(ActorRule::Sample, strided));
    expect_same_bits(actor_direction(ActorRule::Sample, strided, g), sample);
    RuleInputs wide_type = in;
    wide_type.q_a = in.q_a.to(torch::kFloat64);
    EXPECT_FALSE(direction_runs_as_loops(ActorRule::Hybrid, wide_type));
  }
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
