// The fused state learner (agent/fused_learner.hpp) against LibTorch's path: the same losses,
// parameters and Adam states after K updates, for every rule, consolidated and separate, both
// torso updates, each routing, and the baselines' switches it supports; the dense kernels by
// hand; where `auto` picks it; and that a recorded config from before it reads as LibTorch.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "agent/fused_learner.hpp"
#include "agent/learner.hpp"
#include "core/error.hpp"
#include "nn/dense.hpp"
#include "nn/optim_state_key.hpp"
#include "train/config_file.hpp"
#include "train/presets.hpp"
#include "train/train_config.hpp"

namespace cdacn::agent {
namespace {

#define SKIP_WITHOUT_AVX512()  \
  if (!nn::dense::available()) \
  GTEST_SKIP() << "this CPU has no AVX-512: the fused learner cannot run"

// ---- the kernels, by hand ----

TEST(Dense, ForwardIsXTimesWTransposedPlusBias) {
  SKIP_WITHOUT_AVX512();
  // x = [[1, 2, 3], [4, 5, 6]], w = [[1, 0, -1], [2, 1, 0]], b = [0.5, -1]
  const std::vector<float> x{1, 2, 3, 4, 5, 6}, w{1, 0, -1, 2, 1, 0}, b{0.5f, -1};
  std::vector<float> y(4);
  nn::dense::forward(x.data(), 2, 3, w.data(), b.data(), 2, y.data());
  // row 1: 1-3+0.5 = -1.5, 2+2-1 = 3; row 2: 4-6+0.5 = -1.5, 8+5-1 = 12
  EXPECT_EQ(y, (std::vector<float>{-1.5f, 3, -1.5f, 12}));
}

TEST(Dense, BackwardGivesInputAndWeightGradients) {
  SKIP_WITHOUT_AVX512();
  const std::vector<float> x{1, 2, 3, 4, 5, 6}, w{1, 0, -1, 2, 1, 0}, dy{1, -1, 2, 0.5f};
  std::vector<float> dx(6), dw(6), db(2);
  nn::dense::backward_input(dy.data(), 2, 2, w.data(), 3, dx.data());
  // dx = dy w: row 1 = 1*[1,0,-1] - 1*[2,1,0] = [-1,-1,-1]; row 2 = 2*[1,0,-1] + 0.5*[2,1,0]
  EXPECT_EQ(dx, (std::vector<float>{-1, -1, -1, 3, 0.5f, -2}));
  nn::dense::backward_weight(dy.data(), x.data(), 2, 2, 3, dw.data(), db.data());
  // dw = dy^T x: row 1 = 1*[1,2,3] + 2*[4,5,6]; row 2 = -1*[1,2,3] + 0.5*[4,5,6]
  EXPECT_EQ(dw, (std::vector<float>{9, 12, 15, 1, 0.5f, 0}));
  EXPECT_EQ(db, (std::vector<float>{3, -0.5f}));
}

TEST(Dense, AdamStepByHand) {
  SKIP_WITHOUT_AVX512();
  // First step (t = 1), lr 0.1, betas (0.9, 0.999), eps 1e-8, weight decay 0.5:
  // g' = g + 0.5 p; m = 0.1 g'; v = 0.001 g'^2; bias corrections 0.1 and 0.001, so
  // p -= (0.1/0.1) m / (sqrt(v)/sqrt(0.001) + eps) = 0.1 sign(g') (up to eps).
  std::vector<float> p{1, -2}, g{0.5f, 3}, m{0, 0}, v{0, 0};
  nn::dense::AdamStep s{0.9f, 0.999f, 0.1f, 0.001f, 1e-8f, 0.5f, 1.0f, std::sqrt(0.001f)};
  nn::dense::adam(p.data(), g.data(), m.data(), v.data(), 2, s);
  // g' = [1, 2]: m = [0.1, 0.2], v = [0.001, 0.004]
  EXPECT_NEAR(m[0], 0.1f, 1e-7);
  EXPECT_NEAR(m[1], 0.2f, 1e-7);
  EXPECT_NEAR(v[0], 0.001f, 1e-9);
  EXPECT_NEAR(v[1], 0.004f, 1e-9);
  // m-hat = m / 0.1 = g', v-hat = v / 0.001 = g'^2: each moves by lr = 0.1 against g'.
  EXPECT_NEAR(p[0], 0.9f, 1e-6);
  EXPECT_NEAR(p[1], -2.1f, 1e-6);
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
};

std::ostream& operator<<(std::ostream& os, const Case& c) { return os << c.name; }

nn::NetConfig net_of(const Case& c) {
  nn::NetConfig n;
  n.pixels = false;
  n.obs_dim = 6;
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

std::vector<TrainBatch> batches(int k, std::int64_t action_dim = 2) {
  torch::manual_seed(123);
  std::vector<TrainBatch> out;
  for (int i = 0; i < k; ++i) {
    TrainBatch t;
    t.obs = torch::randn({32, 6});
    t.next_obs = torch::randn({32, 6});
    t.action = torch::rand({32, action_dim}) * 2 - 1;
    t.reward = torch::randn({32, 1});
    t.terminated = (torch::rand({32, 1}) < 0.2).to(torch::kFloat32);
    out.push_back(t);
  }
  return out;
}

double max_abs_diff(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

void expect_close(double fused, double reference, const std::string& what) {
  EXPECT_NEAR(fused, reference, 1e-5 * std::max(1.0, std::abs(reference))) << what;
}

class FusedAgainstLibTorch : public ::testing::TestWithParam<Case> {};

TEST_P(FusedAgainstLibTorch, SameLossesParametersAndAdamStatesAfterKUpdates) {
  SKIP_WITHOUT_AVX512();
  const Case& c = GetParam();
  torch::manual_seed(7);
  Learner reference(net_of(c), learner_of(c, Implementation::LibTorch));
  torch::manual_seed(7);
  Learner fused(net_of(c), learner_of(c, Implementation::Fused));
  ASSERT_FALSE(reference.fused());
  ASSERT_TRUE(fused.fused());
  const int k = 25;
  int actor_steps = 0;
  int done = 0;
  for (const TrainBatch& b : batches(k, c.action_dim)) {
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
    EXPECT_LE(max_abs_diff(mine, item.value()), 1e-5) << item.key();
    const double m = max_abs_diff(item.value(), initial[item.key()]);
    moved = std::max(moved, m);
    if (item.key().rfind("actor", 0) == 0 || item.key().rfind("critic.", 0) == 0) {
      EXPECT_GT(m, 1e-6) << item.key() << " never moved";
    }
  }
  EXPECT_GT(moved, 2e-4);  // 25 steps of 2.5e-5 move a parameter by up to 6e-4
  for (const auto& item : reference.target()->named_parameters())
    EXPECT_LE(max_abs_diff(fused.target()->named_parameters()[item.key()], item.value()), 1e-5)
        << "target " << item.key();

  // Adam states: one per parameter in each optimiser, the same step counts and moments.
  for (const bool actor : {true, false}) {
    auto& ro = actor ? reference.actor_optimizer() : reference.critic_optimizer();
    auto& fo = actor ? fused.actor_optimizer() : fused.critic_optimizer();
    const auto& rp = ro.param_groups()[0].params();
    const auto& fp = fo.param_groups()[0].params();
    ASSERT_EQ(rp.size(), fp.size());
    for (std::size_t i = 0; i < rp.size(); ++i) {
      const bool has_r = ro.state().count(cdacn::nn::optim_state_key(ro, rp[i])) > 0;
      ASSERT_EQ(fo.state().count(cdacn::nn::optim_state_key(fo, fp[i])) > 0, has_r)
          << (actor ? "actor" : "critic") << " " << i;
      if (!has_r) continue;
      const auto& rs = static_cast<const torch::optim::AdamParamState&>(
          *ro.state().at(cdacn::nn::optim_state_key(ro, rp[i])));
      const auto& fs = static_cast<const torch::optim::AdamParamState&>(
          *fo.state().at(cdacn::nn::optim_state_key(fo, fp[i])));
      EXPECT_EQ(fs.step(), rs.step());
      // The moments carry the gradients themselves (Adam's step hides their scale): they
      // agree to 1e-4 of their largest entry, where a wrong factor anywhere would be O(1).
      const auto scale = [](const torch::Tensor& t) { return t.abs().max().item<double>(); };
      EXPECT_LE(max_abs_diff(fs.exp_avg(), rs.exp_avg()), 1e-4 * scale(rs.exp_avg()) + 1e-12)
          << (actor ? "actor" : "critic") << " exp_avg " << i;
      EXPECT_LE(max_abs_diff(fs.exp_avg_sq(), rs.exp_avg_sq()),
                1e-4 * scale(rs.exp_avg_sq()) + 1e-20)
          << (actor ? "actor" : "critic") << " exp_avg_sq " << i;
    }
  }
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

INSTANTIATE_TEST_SUITE_P(Configurations, FusedAgainstLibTorch, ::testing::ValuesIn(cases()),
                         [](const auto& info) { return info.param.name; });

TEST(FusedLearner, DeterministicPerSeed) {
  SKIP_WITHOUT_AVX512();
  for (const ActorRule rule :
       {ActorRule::Sample, ActorRule::TemporalDifference, ActorRule::Gradient, ActorRule::Hybrid}) {
    Case c;
    c.rule = rule;
    torch::manual_seed(3);
    Learner a(net_of(c), learner_of(c, Implementation::Fused));
    torch::manual_seed(3);
    Learner b(net_of(c), learner_of(c, Implementation::Fused));
    for (const TrainBatch& batch : batches(10)) {
      a.update(batch);
      b.update(batch);
    }
    const auto pb = b.online()->named_parameters();
    for (const auto& item : a.online()->named_parameters())
      EXPECT_TRUE(torch::equal(item.value(), pb[item.key()]))
          << to_string(rule) << " " << item.key();
  }
}

TEST(FusedLearner, AutoPicksItOnlyWhereItApplies) {
  SKIP_WITHOUT_AVX512();
  Case c;
  const nn::NetConfig state = net_of(c);
  EXPECT_TRUE(Learner(state, learner_of(c, Implementation::Auto)).fused());
  EXPECT_FALSE(Learner(state, learner_of(c, Implementation::LibTorch)).fused());

  LearnerConfig bf16 = learner_of(c, Implementation::Auto);
  bf16.precision = Precision::BF16;
  EXPECT_FALSE(Learner(state, bf16).fused());
  nn::NetConfig twin = state;
  twin.twin_critics = true;
  EXPECT_FALSE(Learner(twin, learner_of(c, Implementation::Auto)).fused());
  nn::NetConfig pixels = state;
  pixels.pixels = true;
  EXPECT_FALSE(Learner(pixels, learner_of(c, Implementation::Auto)).fused());

  // Asked for by name where it cannot run: a clear error naming why.
  try {
    Learner l(pixels, learner_of(c, Implementation::Fused));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'fused' cannot run pixel observations"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(Learner(twin, learner_of(c, Implementation::Fused)), Error);
  bf16.implementation = Implementation::Fused;
  EXPECT_THROW(Learner(state, bf16), Error);
}

TEST(FusedLearner, RefusesAMinibatchOfTheWrongShape) {
  SKIP_WITHOUT_AVX512();
  Case c;
  Learner l(net_of(c), learner_of(c, Implementation::Fused));
  TrainBatch b = batches(1)[0];
  b.obs = torch::randn({32, 5});
  EXPECT_THROW(l.update(b), Error);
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
