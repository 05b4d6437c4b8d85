// The fused learner (agent/fused_learner.hpp) against LibTorch's path: the same losses,
// parameters and Adam states after K updates, for state and pixel networks, every rule,
// consolidated and separate, both torso updates, each routing, and the baselines' switches it
// supports; each set of dense kernels by hand; where `auto` picks it; and that a recorded
// config from before it reads as LibTorch. (The conv layers alone: tests/nn/conv_stack_test.cpp.)
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "agent/fused_learner.hpp"
#include "agent/learner.hpp"
#include "core/error.hpp"
#include "nn/dense.hpp"
#include "nn/optim_state_key.hpp"
#include "test_util.hpp"
#include "train/checkpoint.hpp"
#include "train/config_file.hpp"
#include "train/presets.hpp"
#include "train/train_config.hpp"

namespace cdacn::agent {
namespace {

// ---- the kernels, by hand: each set this CPU runs ----

class Dense : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    if (GetParam() == "avx512" && !nn::dense::avx512_available())
      GTEST_SKIP() << "this CPU has no AVX-512";
  }
  const nn::dense::Kernels& k() const {
    return GetParam() == "avx512" ? nn::dense::avx512() : nn::dense::onednn();
  }
};

TEST_P(Dense, ForwardIsXTimesWTransposedPlusBias) {
  const auto& k = this->k();
  // x = [[1, 2, 3], [4, 5, 6]], w = [[1, 0, -1], [2, 1, 0]], b = [0.5, -1]
  const std::vector<float> x{1, 2, 3, 4, 5, 6}, w{1, 0, -1, 2, 1, 0}, b{0.5f, -1};
  std::vector<float> y(4);
  k.forward(x.data(), 2, 3, w.data(), b.data(), 2, y.data());
  // row 1: 1-3+0.5 = -1.5, 2+2-1 = 3; row 2: 4-6+0.5 = -1.5, 8+5-1 = 12
  EXPECT_EQ(y, (std::vector<float>{-1.5f, 3, -1.5f, 12}));
}

TEST_P(Dense, BackwardGivesInputAndWeightGradients) {
  const auto& k = this->k();
  const std::vector<float> x{1, 2, 3, 4, 5, 6}, w{1, 0, -1, 2, 1, 0}, dy{1, -1, 2, 0.5f};
  std::vector<float> dx(6), dw(6), db(2), da(4);
  k.backward_input(dy.data(), 2, 2, w.data(), 3, dx.data());
  // dx = dy w: row 1 = 1*[1,0,-1] - 1*[2,1,0] = [-1,-1,-1]; row 2 = 2*[1,0,-1] + 0.5*[2,1,0]
  EXPECT_EQ(dx, (std::vector<float>{-1, -1, -1, 3, 0.5f, -2}));
  k.backward_weight(dy.data(), x.data(), 2, 2, 3, dw.data(), db.data());
  // dw = dy^T x: row 1 = 1*[1,2,3] + 2*[4,5,6]; row 2 = -1*[1,2,3] + 0.5*[4,5,6]
  EXPECT_EQ(dw, (std::vector<float>{9, 12, 15, 1, 0.5f, 0}));
  EXPECT_EQ(db, (std::vector<float>{3, -0.5f}));
  // Columns 1 and 2 of dx only: dy w[:, 1:3].
  k.backward_input_columns(dy.data(), 2, 2, w.data(), 3, 1, 2, da.data());
  EXPECT_EQ(da, (std::vector<float>{-1, -1, 0.5f, -2}));
}

TEST_P(Dense, LeakyReluAndItsDerivative) {
  const auto& k = this->k();
  const std::vector<float> z{-2, 0, 3};
  std::vector<float> h(3), d{1, 1, 1};
  k.leaky_relu(z.data(), 3, 0.25f, h.data());
  EXPECT_EQ(h, (std::vector<float>{-0.5f, 0, 3}));
  k.leaky_relu_backward(z.data(), 3, 0.25f, d.data());  // ATen's: the slope at z = 0
  EXPECT_EQ(d, (std::vector<float>{0.25f, 0.25f, 1}));
}

TEST_P(Dense, AdamStepByHand) {
  const auto& k = this->k();
  // First step (t = 1), lr 0.1, betas (0.9, 0.999), eps 1e-8, weight decay 0.5:
  // g' = g + 0.5 p; m = 0.1 g'; v = 0.001 g'^2; bias corrections 0.1 and 0.001, so
  // p -= (0.1/0.1) m / (sqrt(v)/sqrt(0.001) + eps) = 0.1 sign(g') (up to eps).
  std::vector<float> p{1, -2}, g{0.5f, 3}, m{0, 0}, v{0, 0};
  nn::dense::AdamStep s{0.9f, 0.999f, 0.1f, 0.001f, 1e-8f, 0.5f, 1.0f, std::sqrt(0.001f)};
  k.adam(p.data(), g.data(), m.data(), v.data(), 2, s);
  // g' = [1, 2]: m = [0.1, 0.2], v = [0.001, 0.004]
  EXPECT_NEAR(m[0], 0.1f, 1e-7);
  EXPECT_NEAR(m[1], 0.2f, 1e-7);
  EXPECT_NEAR(v[0], 0.001f, 1e-9);
  EXPECT_NEAR(v[1], 0.004f, 1e-9);
  // m-hat = m / 0.1 = g', v-hat = v / 0.001 = g'^2: each moves by lr = 0.1 against g'.
  EXPECT_NEAR(p[0], 0.9f, 1e-6);
  EXPECT_NEAR(p[1], -2.1f, 1e-6);
}

TEST_P(Dense, LongArraysSplitAcrossThreadsGiveTheSameValues) {
  const auto& k = this->k();
  // 100k values (past the point where the loops are split): each equals its own short call.
  const std::int64_t n = 100'000;
  std::vector<float> z(n), h(n), one(1);
  for (std::int64_t i = 0; i < n; ++i) z[i] = std::sin(0.37f * static_cast<float>(i));
  k.leaky_relu(z.data(), n, 0.01f, h.data());
  for (std::int64_t i = 0; i < n; i += 997) {
    k.leaky_relu(z.data() + i, 1, 0.01f, one.data());
    ASSERT_EQ(h[i], one[0]) << i;
  }
}

// The loops run in vector lanes with a scalar remainder: at every length up to 3 vectors of
// 16, each value is the one the formula gives (leaky ReLU: z * (z > 0 ? 1 : slope) is exact,
// so to the bit, sign of zero and NaN included) and the one a call for that element alone gives
// (Adam's lanes against its remainder loop).
TEST_P(Dense, EveryLaneAndTheRemainderGiveTheSameValues) {
  const auto& k = this->k();
  const float slope = 0.01f;
  const auto same_bits = [](float a, float b) {
    return std::memcmp(&a, &b, sizeof a) == 0 || (std::isnan(a) && std::isnan(b));
  };
  for (std::int64_t n = 1; n <= 48; ++n) {
    std::vector<float> z(n);
    for (std::int64_t i = 0; i < n; ++i) z[i] = std::sin(1.7f * static_cast<float>(i + n));
    z[n / 2] = -0.0f;
    if (n > 3) z[1] = std::nanf("");
    if (n > 5) z[n - 2] = -INFINITY;
    std::vector<float> h(n), d(n, 3.0f);
    k.leaky_relu(z.data(), n, slope, h.data());
    k.leaky_relu_backward(z.data(), n, slope, d.data());
    for (std::int64_t i = 0; i < n; ++i) {
      ASSERT_TRUE(same_bits(h[i], z[i] * (z[i] > 0 ? 1.0f : slope))) << n << " " << i;
      ASSERT_TRUE(same_bits(d[i], 3.0f * (z[i] > 0 ? 1.0f : slope))) << n << " " << i;
    }
    ASSERT_TRUE(std::signbit(h[n / 2])) << n;  // -0 * slope
    std::vector<float> p(n), g(n), m(n), v(n);
    for (std::int64_t i = 0; i < n; ++i) {
      p[i] = std::cos(0.3f * static_cast<float>(i));
      g[i] = std::isfinite(z[i]) ? z[i] : 0.5f;
      m[i] = 0.01f * static_cast<float>(i);
      v[i] = 0.001f * static_cast<float>(i);
    }
    for (float decay : {0.0f, 0.5f}) {
      nn::dense::AdamStep s{0.9f, 0.999f, 0.1f, 0.001f, 1e-8f, decay, 0.03f, std::sqrt(0.002f)};
      std::vector<float> pa = p, ma = m, va = v;
      k.adam(pa.data(), g.data(), ma.data(), va.data(), n, s);
      for (std::int64_t i = 0; i < n; ++i) {
        float p1 = p[i], m1 = m[i], v1 = v[i];
        k.adam(&p1, &g[i], &m1, &v1, 1, s);
        ASSERT_TRUE(same_bits(pa[i], p1) && same_bits(ma[i], m1) && same_bits(va[i], v1))
            << "n " << n << " i " << i << " decay " << decay;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Kernels, Dense, ::testing::Values("avx512", "onednn"));

// The elementwise kernels are one formula in both sets (only the products sum in different
// orders): Adam as LibTorch computes it, each operation rounded (a correctly rounded sqrt, no
// fused multiply-add), and leaky ReLU, bit for bit, at every length in and past the vector lanes.
TEST(DenseKernels, ElementwiseKernelsGiveTheSameBitsInBothSets) {
  if (!nn::dense::avx512_available()) GTEST_SKIP() << "this CPU has no AVX-512";
  const auto& a = nn::dense::avx512();
  const auto& b = nn::dense::onednn();
  for (std::int64_t n : {1, 15, 16, 17, 33, 48, 1000, 100'000}) {
    std::vector<float> p(n), g(n), m(n), v(n);
    for (std::int64_t i = 0; i < n; ++i) {
      const auto x = static_cast<float>(i);
      p[i] = std::cos(0.3f * x);
      g[i] = std::sin(1.7f * x + 0.2f) * std::exp(-0.001f * x);
      m[i] = 0.01f * std::sin(x);
      v[i] = 1e-6f * (1 + i % 97);
    }
    for (float decay : {0.0f, 0.01f}) {
      nn::dense::AdamStep s{0.9f, 0.999f, 0.1f, 0.001f, 1e-8f, decay, 3e-4f, std::sqrt(0.002f)};
      std::vector<float> pa = p, ma = m, va = v, pb = p, mb = m, vb = v;
      a.adam(pa.data(), g.data(), ma.data(), va.data(), n, s);
      b.adam(pb.data(), g.data(), mb.data(), vb.data(), n, s);
      for (std::int64_t i = 0; i < n; ++i) {
        ASSERT_EQ(std::memcmp(&pa[i], &pb[i], sizeof(float)), 0) << "p n " << n << " i " << i;
        ASSERT_EQ(std::memcmp(&ma[i], &mb[i], sizeof(float)), 0) << "m n " << n << " i " << i;
        ASSERT_EQ(std::memcmp(&va[i], &vb[i], sizeof(float)), 0) << "v n " << n << " i " << i;
      }
    }
    std::vector<float> ha(n), hb(n), da(g), db(g);
    a.leaky_relu(p.data(), n, 0.01f, ha.data());
    b.leaky_relu(p.data(), n, 0.01f, hb.data());
    a.leaky_relu_backward(p.data(), n, 0.01f, da.data());
    b.leaky_relu_backward(p.data(), n, 0.01f, db.data());
    ASSERT_EQ(std::memcmp(ha.data(), hb.data(), n * sizeof(float)), 0) << n;
    ASSERT_EQ(std::memcmp(da.data(), db.data(), n * sizeof(float)), 0) << n;
  }
}

// ---- against LibTorch's path ----

struct Case {
  std::string name;
  ActorRule rule = ActorRule::Gradient;
  bool consolidated = true;
  nn::TorsoRouting routing = nn::TorsoRouting::Both;
  TorsoUpdate torso_update = TorsoUpdate::TwoAdam;
  double tau = 0;
  std::int64_t policy_delay = 1;
  double weight_decay = 0;
  std::vector<std::int64_t> state_hidden{};
  double action_l2 = 0;
  std::int64_t action_dim = 2;  // every environment has 1; 2 also checks the per-row sums
  int sync_every = 0;           // hard target copies (step 8) between updates, every N
  bool pixels = false;          // the conv torso on 4x84x84 frames (a batch of 8)
  int updates = 25;
  // Pixels over 25 updates: the tolerances below that allow for the chaos of rounding (see
  // pixel_cases).
  bool chaotic = false;
};

std::ostream& operator<<(std::ostream& os, const Case& c) { return os << c.name; }

nn::NetConfig net_of(const Case& c) {
  nn::NetConfig n;
  n.pixels = c.pixels;
  n.obs_dim = c.pixels ? 0 : 6;
  n.action_dim = c.action_dim;
  n.consolidated = c.consolidated;
  n.routing = c.routing;
  n.state_hidden = c.state_hidden;
  return n;
}

LearnerConfig learner_of(const Case& c, Implementation impl) {
  LearnerConfig l;
  l.rule = c.rule;
  l.torso_update = c.torso_update;
  l.tau = c.tau;
  l.policy_delay = c.policy_delay;
  l.critic_weight_decay = c.weight_decay;
  l.action_l2 = c.action_l2;
  // The thesis's step sizes (2.5e-5; the critic's doubled so the two differ). Much larger
  // ones make the comparison chaotic rather than wrong: Adam divides by sqrt(v), so where a
  // gradient coordinate is near zero (the S rule zeroes whole samples) a rounding difference
  // turns into a step of +-lr, and after ~20 steps at lr 1e-3 parameters differ by ~1e-3.
  l.actor_lr = 2.5e-5;
  l.critic_lr = 5e-5;
  l.implementation = impl;
  return l;
}

std::vector<TrainBatch> batches(int k, std::int64_t action_dim = 2, bool pixels = false) {
  torch::manual_seed(123);
  std::vector<TrainBatch> out;
  const std::int64_t rows = pixels ? 8 : 32;
  const auto observations = [&] {
    return pixels ? torch::randint(0, 256, {rows, 4, 84, 84}).to(torch::kUInt8)
                  : torch::randn({rows, 6});
  };
  for (int i = 0; i < k; ++i) {
    TrainBatch t;
    t.obs = observations();
    t.next_obs = observations();
    t.action = torch::rand({rows, action_dim}) * 2 - 1;
    t.reward = torch::randn({rows, 1});
    t.terminated = (torch::rand({rows, 1}) < 0.2).to(torch::kFloat32);
    out.push_back(t);
  }
  return out;
}

double max_abs_diff(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

// Calls f(what, a's Adam state, b's) for each parameter of the two learners' actor and critic
// optimisers, in order (what: "actor 3"); a state is null before its parameter's first step.
template <typename F>
void for_each_adam_pair(Learner& a, Learner& b, F f) {
  for (const bool actor : {true, false}) {
    auto& ao = actor ? a.actor_optimizer() : a.critic_optimizer();
    auto& bo = actor ? b.actor_optimizer() : b.critic_optimizer();
    const auto& ap = ao.param_groups()[0].params();
    const auto& bp = bo.param_groups()[0].params();
    ASSERT_EQ(ap.size(), bp.size()) << (actor ? "actor" : "critic");
    const auto state = [](torch::optim::Adam& o, const torch::Tensor& p) {
      const auto it = o.state().find(nn::optim_state_key(o, p));
      return it == o.state().end()
                 ? nullptr
                 : static_cast<const torch::optim::AdamParamState*>(it->second.get());
    };
    for (std::size_t i = 0; i < ap.size(); ++i)
      f(std::string(actor ? "actor " : "critic ") + std::to_string(i), state(ao, ap[i]),
        state(bo, bp[i]));
  }
}

void expect_close(double fused, double reference, const std::string& what) {
  EXPECT_NEAR(fused, reference, 1e-5 * std::max(1.0, std::abs(reference))) << what;
}

class FusedAgainstLibTorch : public ::testing::TestWithParam<Case> {};

TEST_P(FusedAgainstLibTorch, SameLossesParametersAndAdamStatesAfterKUpdates) {
  const Case& c = GetParam();
  torch::manual_seed(7);
  Learner reference(net_of(c), learner_of(c, Implementation::LibTorch));
  torch::manual_seed(7);
  Learner fused(net_of(c), learner_of(c, Implementation::Fused));
  ASSERT_FALSE(reference.fused());
  ASSERT_TRUE(fused.fused());
  const int k = c.updates;
  // Parameters: a coordinate whose gradient is within rounding of zero may take Adam's full step
  // (lr 2.5e-5) either way, so over 25 pixel updates up to 8 such steps apart. Moments: the
  // relative norm of their difference (a rounding's flip of one sample's rule decision or of one
  // leaky ReLU's sign moves a whole row).
  const double param_tolerance = c.chaotic ? 2e-4 : 1e-5;
  const double moment_tolerance = c.chaotic ? 0.1 : c.pixels ? 1e-5 : 0;
  int actor_steps = 0;
  int done = 0;
  for (const TrainBatch& b : batches(k, c.action_dim, c.pixels)) {
    const UpdateStats r = reference.update(b);
    const UpdateStats f = fused.update(b);
    if (c.sync_every > 0 && ++done % c.sync_every == 0) {  // step 8: the targets become copies
      reference.sync_target();
      fused.sync_target();
    }
    ASSERT_EQ(f.actor_updated, r.actor_updated);
    actor_steps += r.actor_updated;
    expect_close(f.critic_loss, r.critic_loss, "critic loss");
    expect_close(f.actor_loss, r.actor_loss, "actor loss");
    expect_close(f.mean_q, r.mean_q, "mean Q");
    EXPECT_DOUBLE_EQ(f.active_fraction, r.active_fraction);
    // The share of better samples: NaN on both for TD and on delayed steps, else the same
    // share (one sample's comparison may flip by rounding in a chaotic case).
    if (std::isnan(r.better_sample_fraction)) {
      EXPECT_TRUE(std::isnan(f.better_sample_fraction)) << f.better_sample_fraction;
      EXPECT_TRUE(c.rule == ActorRule::TemporalDifference || !r.actor_updated);
    } else {
      EXPECT_NEAR(f.better_sample_fraction, r.better_sample_fraction,
                  c.chaotic ? 1.0 / static_cast<double>(b.obs.size(0)) : 0.0);
    }
  }
  EXPECT_GT(actor_steps, 0);
  EXPECT_EQ(fused.updates(), reference.updates());

  const auto ref_params = reference.online()->named_parameters();
  const auto fused_params = fused.online()->named_parameters();
  const auto initial = [&] {  // how far training moved each parameter
    torch::manual_seed(7);
    Learner fresh(net_of(c), learner_of(c, Implementation::LibTorch));
    return fresh.online()->named_parameters();
  }();
  double moved = 0;  // guards against a test that passes because nothing moved
  for (const auto& item : ref_params) {
    const torch::Tensor& mine = fused_params[item.key()];
    EXPECT_LE(max_abs_diff(mine, item.value()), param_tolerance) << item.key();
    const double m = max_abs_diff(item.value(), initial[item.key()]);
    moved = std::max(moved, m);
    if (item.key().rfind("actor", 0) == 0 || item.key().rfind("critic.", 0) == 0) {
      EXPECT_GT(m, 1e-6) << item.key() << " never moved";
    }
  }
  EXPECT_GT(moved, 2e-5 * k / 3);  // k steps of 2.5e-5 move a parameter by up to k * 2.5e-5
  for (const auto& item : reference.target()->named_parameters())
    EXPECT_LE(max_abs_diff(fused.target()->named_parameters()[item.key()], item.value()),
              param_tolerance)
        << "target " << item.key();

  // Adam states: one per parameter in each optimiser, the same step counts and moments.
  for_each_adam_pair(
      fused, reference, [&](const std::string& what, const auto* fs, const auto* rs) {
        ASSERT_EQ(fs != nullptr, rs != nullptr) << what;
        if (!rs) return;
        EXPECT_EQ(fs->step(), rs->step()) << what;
        if (moment_tolerance > 0) {  // pixels: relative norms
          const auto relative = [](const torch::Tensor& a, const torch::Tensor& b) {
            return ((a - b).norm() / b.norm().clamp_min(1e-30)).item<double>();
          };
          EXPECT_LE(relative(fs->exp_avg(), rs->exp_avg()), moment_tolerance) << what;
          EXPECT_LE(relative(fs->exp_avg_sq(), rs->exp_avg_sq()), moment_tolerance) << what;
          return;
        }
        // The moments carry the gradients themselves (Adam's step hides their scale): they
        // agree to 1e-4 of their largest entry, where a wrong factor anywhere would be O(1).
        const auto scale = [](const torch::Tensor& t) { return t.abs().max().item<double>(); };
        EXPECT_LE(max_abs_diff(fs->exp_avg(), rs->exp_avg()), 1e-4 * scale(rs->exp_avg()) + 1e-12)
            << what << " exp_avg";
        EXPECT_LE(max_abs_diff(fs->exp_avg_sq(), rs->exp_avg_sq()),
                  1e-4 * scale(rs->exp_avg_sq()) + 1e-20)
            << what << " exp_avg_sq";
      });
}

std::vector<Case> cases() {
  std::vector<Case> out;
  const std::vector<std::pair<std::string, ActorRule>> rules{{"S", ActorRule::Sample},
                                                             {"TD", ActorRule::TemporalDifference},
                                                             {"G", ActorRule::Gradient},
                                                             {"H", ActorRule::Hybrid}};
  for (const auto& [name, rule] : rules) {
    Case c;
    c.rule = rule;
    c.name = "C_DACN_" + name;
    out.push_back(c);
    c.consolidated = false;
    c.name = "DACN_" + name;
    out.push_back(c);
  }
  Case summed;
  summed.torso_update = TorsoUpdate::Summed;
  summed.name = "C_DACN_G_summed";
  out.push_back(summed);
  Case critic_only;
  critic_only.routing = nn::TorsoRouting::CriticOnly;
  critic_only.name = "C_DACN_G_routing_critic";
  out.push_back(critic_only);
  Case actor_only;
  actor_only.routing = nn::TorsoRouting::ActorOnly;
  actor_only.rule = ActorRule::Sample;
  actor_only.name = "C_DACN_S_routing_actor";
  out.push_back(actor_only);
  Case ddpg;
  ddpg.consolidated = false;
  ddpg.tau = 0.005;
  ddpg.weight_decay = 1e-2;
  ddpg.name = "DDPG_soft_targets_weight_decay";
  out.push_back(ddpg);
  Case delayed;
  delayed.policy_delay = 3;
  delayed.name = "C_DACN_G_policy_delay_3";
  out.push_back(delayed);
  Case penalty;
  penalty.consolidated = false;
  penalty.action_l2 = 0.5;
  penalty.name = "DACN_G_action_l2";
  out.push_back(penalty);
  // One action dimension, as every environment has, with the thesis's hard target copies
  // between updates (every 5 of the 25), for each rule and both architectures.
  for (const auto& [name, rule] : rules)
    for (const bool consolidated : {true, false}) {
      Case one;
      one.rule = rule;
      one.consolidated = consolidated;
      one.action_dim = 1;
      one.sync_every = 5;
      one.name = std::string(consolidated ? "C_DACN_" : "DACN_") + name + "_one_action_synced";
      out.push_back(one);
    }
  Case deep;
  deep.state_hidden = {64, 32};
  deep.rule = ActorRule::Hybrid;
  deep.name = "C_DACN_H_two_hidden_layers";
  out.push_back(deep);
  return out;
}

// The pixel networks (Figure 5's conv torso, batches of 8 frames): every rule, both
// architectures, both torso updates, each routing, and the switches, as for state; each twice.
// After 3 updates everything agrees to ~1e-6 (measured: at most 2.5e-6 relative for the
// moments), so the tolerance there is 1e-5, and dropping any term breaks it. Over 25 updates
// most cases still agree to ~1e-6, but a few diverge to 1e-3..6e-2 (measured, 2026-12-17): a
// leaky ReLU or a rule's per-sample decision (TD's sign of deltaC, S and H's comparison of
// Q(s, pi) with Q(s, a)) sits within rounding of its threshold, takes the other side, and the
// runs part as any two roundings of a chaotic system do; the losses still agree to 1e-5.
std::vector<Case> pixel_cases(bool long_run) {
  std::vector<Case> out;
  for (Case c : cases()) {
    if (!c.state_hidden.empty()) continue;  // a state torso's setting
    c.pixels = true;
    c.updates = long_run ? 25 : 3;
    c.chaotic = long_run;
    c.sync_every = c.sync_every > 0 && !long_run ? 1 : c.sync_every;
    c.name = "pixels_" + c.name + (long_run ? "_25_updates" : "_3_updates");
    out.push_back(c);
  }
  return out;
}

INSTANTIATE_TEST_SUITE_P(Pixels, FusedAgainstLibTorch, ::testing::ValuesIn(pixel_cases(false)),
                         [](const auto& info) { return info.param.name; });
INSTANTIATE_TEST_SUITE_P(PixelsLong, FusedAgainstLibTorch, ::testing::ValuesIn(pixel_cases(true)),
                         [](const auto& info) { return info.param.name; });

INSTANTIATE_TEST_SUITE_P(Configurations, FusedAgainstLibTorch, ::testing::ValuesIn(cases()),
                         [](const auto& info) { return info.param.name; });

TEST(FusedLearner, DeterministicPerSeed) {
  for (const bool pixels : {false, true})
    for (const ActorRule rule : {ActorRule::Sample, ActorRule::TemporalDifference,
                                 ActorRule::Gradient, ActorRule::Hybrid}) {
      Case c;
      c.rule = rule;
      c.pixels = pixels;
      torch::manual_seed(3);
      Learner a(net_of(c), learner_of(c, Implementation::Fused));
      torch::manual_seed(3);
      Learner b(net_of(c), learner_of(c, Implementation::Fused));
      for (const TrainBatch& batch : batches(pixels ? 3 : 10, 2, pixels)) {
        a.update(batch);
        b.update(batch);
      }
      const auto pb = b.online()->named_parameters();
      for (const auto& item : a.online()->named_parameters())
        EXPECT_TRUE(torch::equal(item.value(), pb[item.key()]))
            << (pixels ? "pixels " : "state ") << to_string(rule) << " " << item.key();
    }
}

TEST(FusedLearner, AutoPicksItWhereverItApplies) {
  Case c;
  const nn::NetConfig state = net_of(c);
  EXPECT_TRUE(Learner(state, learner_of(c, Implementation::Auto)).fused());
  EXPECT_FALSE(Learner(state, learner_of(c, Implementation::LibTorch)).fused());
  EXPECT_TRUE(Learner(state, learner_of(c, Implementation::Fused)).fused());
  nn::NetConfig pixels = state;
  pixels.pixels = true;
  EXPECT_TRUE(Learner(pixels, learner_of(c, Implementation::Auto)).fused());
  EXPECT_FALSE(Learner(pixels, learner_of(c, Implementation::LibTorch)).fused());

  LearnerConfig bf16 = learner_of(c, Implementation::Auto);
  bf16.precision = Precision::BF16;
  EXPECT_FALSE(Learner(state, bf16).fused());
  EXPECT_FALSE(Learner(pixels, bf16).fused());
  nn::NetConfig twin = pixels;
  twin.twin_critics = true;
  EXPECT_FALSE(Learner(twin, learner_of(c, Implementation::Auto)).fused());
  LearnerConfig smoothing = learner_of(c, Implementation::Auto);
  smoothing.target_noise = 0.2;
  EXPECT_FALSE(Learner(pixels, smoothing).fused());

  // Asked for by name where it cannot run: a clear error naming why.
  try {
    Learner l(twin, learner_of(c, Implementation::Fused));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'fused' cannot run twin critics (TD3)"),
              std::string::npos)
        << e.what();
  }
  bf16.implementation = Implementation::Fused;
  EXPECT_THROW(Learner(pixels, bf16), Error);
  smoothing.implementation = Implementation::Fused;
  EXPECT_THROW(Learner(state, smoothing), Error);
}

TEST(FusedLearner, RefusesAMinibatchOfTheWrongShape) {
  Case c;
  Learner l(net_of(c), learner_of(c, Implementation::Fused));
  TrainBatch b = batches(1)[0];
  b.obs = torch::randn({32, 5});
  EXPECT_THROW(l.update(b), Error);

  c.pixels = true;
  Learner p(net_of(c), learner_of(c, Implementation::Fused));
  const TrainBatch good = batches(1, 2, true)[0];
  b = good;
  b.obs = good.obs.to(torch::kFloat32);  // frames are uint8, as replay keeps them
  EXPECT_THROW(p.update(b), Error);
  b = good;
  b.obs = good.obs.slice(1, 0, 3).contiguous();  // 3 frames, not 4
  b.next_obs = b.obs;
  try {
    p.update(b);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("uint8 frames [B, 4, 84, 84]"), std::string::npos)
        << e.what();
  }
  b = good;
  b.next_obs = good.next_obs.slice(0, 0, 4);  // fewer next frames than frames
  EXPECT_THROW(p.update(b), Error);
  EXPECT_NO_THROW(p.update(good));
}

// The fused learner trains the learner's own tensors, so its checkpoints are LibTorch's: a pixel
// learner's state saved after fused updates loads into a LibTorch learner exactly (parameters,
// targets, both Adams' moments and step counts), and the next update agrees to rounding; and
// back.
TEST(FusedLearner, PixelCheckpointsLoadIntoTheLibTorchPathAndBack) {
  Case c;
  c.pixels = true;
  c.rule = ActorRule::Hybrid;
  const auto batch = batches(4, 2, true);
  const cdacn::testing::TempDir dir;
  for (const bool fused_first : {true, false}) {
    const Implementation first = fused_first ? Implementation::Fused : Implementation::LibTorch;
    const Implementation second = fused_first ? Implementation::LibTorch : Implementation::Fused;
    torch::manual_seed(11);
    Learner a(net_of(c), learner_of(c, first));
    for (int i = 0; i < 3; ++i) a.update(batch[i]);
    a.sync_target();
    const auto file = dir.path() / (fused_first ? "fused.pt" : "libtorch.pt");
    train::save_learner_state(a, file);
    torch::manual_seed(99);  // other initial weights: everything must come from the file
    Learner b(net_of(c), learner_of(c, second));
    train::load_learner_state(b, file);
    ASSERT_EQ(b.fused(), !fused_first);
    const auto pb = b.online()->named_parameters();
    for (const auto& item : a.online()->named_parameters())
      EXPECT_TRUE(torch::equal(item.value(), pb[item.key()])) << item.key();
    const auto tb = b.target()->named_parameters();
    for (const auto& item : a.target()->named_parameters())
      EXPECT_TRUE(torch::equal(item.value(), tb[item.key()])) << "target " << item.key();
    for_each_adam_pair(a, b, [](const std::string& what, const auto* as, const auto* bs) {
      ASSERT_TRUE(as && bs) << what;
      EXPECT_EQ(as->step(), bs->step()) << what;
      EXPECT_TRUE(torch::equal(as->exp_avg(), bs->exp_avg())) << what;
      EXPECT_TRUE(torch::equal(as->exp_avg_sq(), bs->exp_avg_sq())) << what;
    });
    const UpdateStats ra = a.update(batch[3]), rb = b.update(batch[3]);
    expect_close(rb.critic_loss, ra.critic_loss, "critic loss after loading");
    expect_close(rb.actor_loss, ra.actor_loss, "actor loss after loading");
    const auto after = b.online()->named_parameters();
    for (const auto& item : a.online()->named_parameters())
      EXPECT_LE(max_abs_diff(after[item.key()], item.value()), 1e-5) << item.key();
  }
}

// A learner made on one thread and updated on another (oneDNN's memory and primitives live on
// the process's engine; each thread has its own stream): the same update as on the first.
TEST(FusedLearner, APixelLearnerMadeOnOneThreadUpdatesOnAnother) {
  Case c;
  c.pixels = true;
  const auto batch = batches(2, 2, true);
  torch::manual_seed(5);
  Learner here(net_of(c), learner_of(c, Implementation::Fused));
  torch::manual_seed(5);
  Learner there(net_of(c), learner_of(c, Implementation::Fused));
  here.update(batch[0]);
  there.update(batch[0]);
  std::string error;
  std::thread other([&] {
    try {
      there.update(batch[1]);
    } catch (const std::exception& e) {
      error = e.what();
    }
  });
  other.join();
  ASSERT_EQ(error, "");
  here.update(batch[1]);
  const auto pt = there.online()->named_parameters();
  for (const auto& item : here.online()->named_parameters())
    EXPECT_LE(max_abs_diff(pt[item.key()], item.value()), 1e-6) << item.key();
}

TEST(FusedLearner, ConfigKeyAndRecordedConfigsFromBeforeIt) {
  train::TrainConfig c = train::preset("acrobot-state");
  EXPECT_EQ(c.learner.implementation, Implementation::Auto);
  c.set("run.learner", "libtorch");
  EXPECT_EQ(c.learner.implementation, Implementation::LibTorch);
  EXPECT_THROW(c.set("run.learner", "cuda"), Error);
  // A recorded config without the key ran LibTorch's path: it reads so, and resumes so.
  std::string text = train::preset("acrobot-state").to_toml();
  const auto at = text.find("learner = \"auto\"\n");
  ASSERT_NE(at, std::string::npos) << text;
  EXPECT_EQ(train::load_recorded_config_text(text, "new").learner.implementation,
            Implementation::Auto);
  text.erase(at, std::string("learner = \"auto\"\n").size());
  EXPECT_EQ(train::load_recorded_config_text(text, "old").learner.implementation,
            Implementation::LibTorch);
}

}  // namespace
}  // namespace cdacn::agent
