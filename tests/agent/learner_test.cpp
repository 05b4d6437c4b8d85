// Networks (thesis Figures 4 and 5) and the learner's update (Algorithm 2): shapes, the
// consolidated switch and torso routing, target copies, eq. (1), the target-shift loss, and
// that one actor step moves pi(s) along deltaA while critic steps reduce the TD error.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>

#include "agent/learner.hpp"
#include "core/error.hpp"
#include "nn/dense.hpp"
#include "nn/networks.hpp"
#include "nn/optim_state_key.hpp"

namespace cdacn::agent {
namespace {

// LibTorch's path, named: `auto` takes the fused learner on a CPU with AVX-512, and these tests
// check LibTorch's arithmetic (the fused learner is compared with it in fused_learner_test.cpp).
LearnerConfig libtorch_config() {
  LearnerConfig c;
  c.implementation = Implementation::LibTorch;
  return c;
}

nn::NetConfig state_net(bool consolidated, nn::TorsoRouting routing = nn::TorsoRouting::Both) {
  nn::NetConfig c;
  c.pixels = false;
  c.obs_dim = 5;
  c.action_dim = 2;
  c.consolidated = consolidated;
  c.routing = routing;
  return c;
}

TrainBatch random_batch(std::int64_t b, std::int64_t obs_dim, std::int64_t n) {
  TrainBatch t;
  t.obs = torch::randn({b, obs_dim});
  t.next_obs = torch::randn({b, obs_dim});
  t.action = torch::rand({b, n}) * 2 - 1;
  t.reward = torch::randn({b, 1});
  t.terminated = (torch::rand({b, 1}) < 0.2).to(torch::kFloat32);
  return t;
}

TEST(Networks, PixelShapesFollowFigure5) {
  torch::manual_seed(0);
  nn::NetConfig c;
  c.pixels = true;
  c.action_dim = 3;
  nn::ActorCritic net(c);
  const auto obs = torch::randint(0, 256, {2, 4, 84, 84}, torch::kUInt8);
  const auto f = net->features(obs);
  EXPECT_EQ(f.actor.sizes(), (std::vector<std::int64_t>{2, 256}));
  const auto pi = net->pi(f.actor);
  EXPECT_EQ(pi.sizes(), (std::vector<std::int64_t>{2, 3}));
  EXPECT_LE(pi.abs().max().item<float>(), 1.0f);
  EXPECT_EQ(net->q(f.critic, pi).sizes(), (std::vector<std::int64_t>{2, 1}));
  // Parameters: conv 4*64*64+64, 64*64*16+64, 64*64*9+64, fc 3136*256+256,
  // actor 256*128+128 + 128*3+3, critic (256+3)*128+128 + 128+1.
  const std::int64_t torso =
      (4 * 64 * 64 + 64) + (64 * 64 * 16 + 64) + (64 * 64 * 9 + 64) + (3136 * 256 + 256);
  const std::int64_t heads = (256 * 128 + 128) + (128 * 3 + 3) + (259 * 128 + 128) + 129;
  EXPECT_EQ(nn::parameter_count(*net), torso + heads);
  c.consolidated = false;
  nn::ActorCritic separate(c);
  EXPECT_EQ(nn::parameter_count(*separate), 2 * torso + heads);
}

TEST(Networks, ChannelsLastIsTheSameMathsAsNchw) {
  // run.channels_last only reorders the conv input: outputs and gradients agree with the NCHW
  // path to fp32 rounding (the sums are taken in another order, so not bit for bit).
  torch::manual_seed(3);
  nn::NetConfig c;
  c.pixels = true;
  c.action_dim = 2;
  nn::ActorCritic fast(c);
  c.channels_last = false;
  nn::ActorCritic plain(c);
  plain->copy_from(*fast);
  const auto obs = torch::randint(0, 256, {8, 4, 84, 84}, torch::kUInt8);
  const auto a = torch::rand({8, 2}) * 2 - 1;
  const auto loss = [&](nn::ActorCritic& net) {
    const auto f = net->features(obs);
    return net->q(f.critic, a).sum() + net->pi(f.actor).pow(2).sum();
  };
  const auto lf = loss(fast), lp = loss(plain);
  EXPECT_NEAR(lf.item<double>(), lp.item<double>(), 1e-5 * std::abs(lp.item<double>()) + 1e-6);
  lf.backward();
  lp.backward();
  const auto pf = fast->parameters(), pp = plain->parameters();
  ASSERT_EQ(pf.size(), pp.size());
  for (std::size_t i = 0; i < pf.size(); ++i) {
    const double scale = pp[i].grad().abs().max().item<double>() + 1e-12;
    EXPECT_LT((pf[i].grad() - pp[i].grad()).abs().max().item<double>() / scale, 1e-4) << i;
  }
}

TEST(Networks, StateTorsoAndBadConfig) {
  nn::NetConfig c = state_net(true);
  c.state_hidden = {64};
  nn::ActorCritic net(c);
  EXPECT_EQ(net->act(torch::zeros({7, 5})).sizes(), (std::vector<std::int64_t>{7, 2}));
  c.obs_dim = 0;
  EXPECT_THROW(nn::ActorCritic{c}, Error);
  EXPECT_THROW(nn::parse_routing("torso"), Error);
}

TEST(Networks, OptimiserParameterGroupsFollowTheRouting) {
  const auto count = [](const std::vector<torch::Tensor>& ps) {
    std::int64_t n = 0;
    for (const auto& p : ps) n += p.numel();
    return n;
  };
  for (auto routing :
       {nn::TorsoRouting::Both, nn::TorsoRouting::CriticOnly, nn::TorsoRouting::ActorOnly}) {
    nn::ActorCritic net(state_net(true, routing));
    // Every parameter is owned by exactly one optimiser.
    EXPECT_EQ(count(net->actor_parameters()) + count(net->critic_parameters()),
              nn::parameter_count(*net));
  }
  nn::ActorCritic sep(state_net(false));
  EXPECT_EQ(count(sep->actor_parameters()) + count(sep->critic_parameters()),
            nn::parameter_count(*sep));
}

TEST(Learner, CriticTargetIsEquationOne) {
  const auto r = torch::tensor({1.0f, 2.0f}).reshape({2, 1});
  const auto term = torch::tensor({0.0f, 1.0f}).reshape({2, 1});
  const auto q = torch::tensor({10.0f, 10.0f}).reshape({2, 1});
  const auto y = critic_target(r, term, 0.9, q);
  EXPECT_FLOAT_EQ(y[0][0].item<float>(), 10.0f);  // 1 + 0.9 * 10
  EXPECT_FLOAT_EQ(y[1][0].item<float>(), 2.0f);   // terminal: no bootstrap
}

TEST(Learner, TargetShiftLossGradientIsMinusDeltaAOverB) {
  auto pi = torch::tensor({0.1f, -0.2f, 0.3f, 0.4f}).reshape({2, 2}).requires_grad_(true);
  const auto delta = torch::tensor({1.0f, 2.0f, -3.0f, 0.0f}).reshape({2, 2});
  const auto loss = target_shift_loss(pi, delta);
  EXPECT_FLOAT_EQ(loss.item<float>(), 0.5f * (1 + 4 + 9 + 0) / 2);
  loss.backward();
  EXPECT_TRUE(torch::allclose(pi.grad(), -delta / 2));
}

TEST(Learner, ActionPenaltyIsHalfCTimesTheSquaredNormAndPullsPiTowardsZero) {
  auto pi = torch::tensor({0.5f, -1.0f, 0.0f, 2.0f}).reshape({2, 2}).requires_grad_(true);
  const auto loss = action_penalty(pi, 0.4);
  EXPECT_FLOAT_EQ(loss.item<float>(), 0.2f * (1.25f + 4.0f) / 2);  // 0.4/2 * mean(1.25, 4)
  loss.backward();
  EXPECT_TRUE(torch::allclose(pi.grad(), 0.4 * pi.detach() / 2));  // c pi / B
}

TEST(Learner, WithActionL2TheActorLossGainsThePenaltyAndTheActorMovesInwards) {
  const auto batch = random_batch(64, 5, 2);
  LearnerConfig lc = libtorch_config();
  lc.actor_lr = 1e-5;
  torch::manual_seed(3);
  Learner plain(state_net(false), lc);
  lc.action_l2 = 2.0;
  torch::manual_seed(3);
  Learner penalised(state_net(false), lc);
  const auto t0 = plain.compute_terms(batch), t1 = penalised.compute_terms(batch);
  const auto pi0 = t0.pi.detach();
  EXPECT_NEAR(t1.actor_loss.item<double>() - t0.actor_loss.item<double>(),
              action_penalty(pi0, 2.0).item<double>(), 1e-6);
  // The rule's deltaA is unchanged (the penalty is a loss term, not a new direction).
  EXPECT_TRUE(torch::equal(t0.delta_a, t1.delta_a));
  // One step each: the penalised actor ends nearer to zero, along -pi.
  plain.update(batch);
  penalised.update(batch);
  const auto moved = penalised.act(batch.obs) - plain.act(batch.obs);
  EXPECT_LT((moved * pi0).sum().item<float>(), 0.0f);
  lc.action_l2 = -1;
  EXPECT_THROW(Learner(state_net(false), lc), Error);
  lc.action_l2 = std::numeric_limits<double>::infinity();
  EXPECT_THROW(Learner(state_net(false), lc), Error);
}

TEST(Learner, TargetIsADeepCopyRefreshedOnlyBySync) {
  torch::manual_seed(1);
  LearnerConfig lc = libtorch_config();
  lc.critic_lr = lc.actor_lr = 1e-2;
  Learner learner(state_net(true), lc);
  const auto before = learner.target()->parameters()[0].clone();
  EXPECT_TRUE(torch::equal(learner.online()->parameters()[0], before));
  learner.update(random_batch(32, 5, 2));
  EXPECT_TRUE(torch::equal(learner.target()->parameters()[0], before));  // not aliased
  EXPECT_FALSE(torch::equal(learner.online()->parameters()[0], before));
  learner.sync_target();
  const auto on = learner.online()->parameters(), tg = learner.target()->parameters();
  for (std::size_t i = 0; i < on.size(); ++i) {
    EXPECT_TRUE(torch::equal(on[i], tg[i]));
    EXPECT_NE(on[i].data_ptr(), tg[i].data_ptr());
  }
}

// One update with separate networks (the actor is moved by the actor loss alone): the change
// of pi(s) on the batch points along deltaA, for every rule.
TEST(Learner, OneActorStepMovesPiAlongDeltaAForEachRule) {
  for (auto rule :
       {ActorRule::Sample, ActorRule::TemporalDifference, ActorRule::Gradient, ActorRule::Hybrid}) {
    torch::manual_seed(2);
    LearnerConfig lc = libtorch_config();
    lc.rule = rule;
    // Small enough for the first-order regime: Adam's first step moves every parameter by
    // about lr whatever its gradient's size, so a large lr overshoots a small deltaA.
    lc.actor_lr = 1e-5;
    Learner learner(state_net(false), lc);
    const auto batch = random_batch(64, 5, 2);
    const auto terms = learner.compute_terms(batch);
    const auto delta = terms.delta_a.detach();
    ASSERT_GT(delta.abs().sum().item<float>(), 0.0f) << to_string(rule);
    const auto pi0 = terms.pi.detach();
    learner.update(batch);
    const auto pi1 = learner.act(batch.obs);
    const float along = ((pi1 - pi0) * delta).sum().item<float>();
    EXPECT_GT(along, 0.0f) << "rule " << to_string(rule);
    // And the actor loss towards the same fixed goal went down.
    const float before = 0.5f * delta.pow(2).sum(1).mean().item<float>();
    const float after = 0.5f * (pi1 - (pi0 + delta)).pow(2).sum(1).mean().item<float>();
    EXPECT_LT(after, before) << "rule " << to_string(rule);
  }
}

// The share of better samples an update reports: the share of rows with Q(s, a) > Q(s, pi(s)),
// counted here from the terms the update applies; none for TD, which never evaluates Q(s, pi).
TEST(Learner, ReportsTheShareOfSamplesBetterThanThePolicy) {
  for (auto rule :
       {ActorRule::Sample, ActorRule::TemporalDifference, ActorRule::Gradient, ActorRule::Hybrid}) {
    torch::manual_seed(2);
    LearnerConfig lc = libtorch_config();
    lc.rule = rule;
    Learner learner(state_net(true), lc);
    const std::int64_t rows = 64;
    const auto terms = learner.compute_terms(random_batch(rows, 5, 2));
    const UpdateStats s = learner.apply(terms);
    ASSERT_TRUE(s.actor_updated);
    if (rule == ActorRule::TemporalDifference) {
      EXPECT_FALSE(terms.q_pi.defined());
      EXPECT_TRUE(std::isnan(s.better_sample_fraction)) << s.better_sample_fraction;
      continue;
    }
    const auto q_a = terms.q_a.detach().contiguous(), q_pi = terms.q_pi.contiguous();
    std::int64_t better = 0;
    for (std::int64_t i = 0; i < rows; ++i)
      better += q_a[i][0].item<float>() > q_pi[i][0].item<float>();
    EXPECT_GT(better, 0) << to_string(rule);  // a batch with both kinds of rows
    EXPECT_LT(better, rows) << to_string(rule);
    EXPECT_DOUBLE_EQ(s.better_sample_fraction,
                     static_cast<double>(better) / static_cast<double>(rows))
        << to_string(rule);
  }
}

TEST(Learner, CriticStepsReduceTheTdErrorOnAFixedBatch) {
  for (bool consolidated : {true, false}) {
    torch::manual_seed(3);
    LearnerConfig lc = libtorch_config();
    lc.critic_lr = 1e-3;
    Learner learner(state_net(consolidated), lc);
    const auto batch = random_batch(32, 5, 2);
    const double first = learner.update(batch).critic_loss;
    double last = first;
    for (int i = 0; i < 100; ++i) last = learner.update(batch).critic_loss;
    EXPECT_LT(last, 0.5 * first) << "consolidated " << consolidated;
  }
}

TEST(Learner, RoutingDecidesWhichLossTrainsTheSharedTorso) {
  const auto torso_grad = [](nn::TorsoRouting routing, bool actor_loss) {
    torch::manual_seed(4);
    Learner learner(state_net(true, routing), libtorch_config());
    auto terms = learner.compute_terms(random_batch(16, 5, 2));
    (actor_loss ? terms.actor_loss : terms.critic_loss).backward();
    const auto p = learner.online()->named_parameters()["torso.layers.0.weight"];
    return p.grad().defined() ? p.grad().abs().sum().item<float>() : 0.0f;
  };
  EXPECT_GT(torso_grad(nn::TorsoRouting::Both, true), 0.0f);
  EXPECT_GT(torso_grad(nn::TorsoRouting::Both, false), 0.0f);
  EXPECT_EQ(torso_grad(nn::TorsoRouting::CriticOnly, true), 0.0f);
  EXPECT_GT(torso_grad(nn::TorsoRouting::CriticOnly, false), 0.0f);
  EXPECT_GT(torso_grad(nn::TorsoRouting::ActorOnly, true), 0.0f);
  EXPECT_EQ(torso_grad(nn::TorsoRouting::ActorOnly, false), 0.0f);
}

TEST(Learner, DeltaAIsAConstantNoActorGradientReachesTheCritic) {
  torch::manual_seed(5);
  Learner learner(state_net(false), libtorch_config());
  auto terms = learner.compute_terms(random_batch(16, 5, 2));
  terms.actor_loss.backward();
  for (const auto& item : learner.online()->named_parameters()) {
    if (item.key().rfind("critic", 0) != 0) continue;  // critic head and critic torso
    const auto g = item.value().grad();
    EXPECT_TRUE(!g.defined() || g.abs().sum().item<float>() == 0.0f) << item.key();
  }
}

TEST(Learner, Bf16ModeStillLearnsAndKeepsFp32State) {
  // run.precision = "bf16": conv/linear layers in bfloat16, everything the learner keeps in
  // fp32. The critic still fits a fixed batch and the actor still moves along deltaA.
  for (bool pixels : {false, true}) {
    torch::manual_seed(3);
    nn::NetConfig net = state_net(true);
    TrainBatch batch = random_batch(16, 5, 2);
    if (pixels) {
      net.pixels = true;
      batch.obs = torch::randint(0, 256, {16, 4, 84, 84}, torch::kUInt8);
      batch.next_obs = torch::randint(0, 256, {16, 4, 84, 84}, torch::kUInt8);
    }
    LearnerConfig lc = libtorch_config();
    lc.critic_lr = 1e-3;
    lc.actor_lr = 1e-3;
    lc.precision = agent::Precision::BF16;
    Learner learner(net, lc);
    const auto t = learner.compute_terms(batch);
    for (const auto& x : {t.y, t.q_a, t.pi, t.delta_a, t.critic_loss, t.actor_loss})
      EXPECT_EQ(x.scalar_type(), torch::kFloat32) << "pixels " << pixels;
    const auto pi0 = learner.act(batch.obs);
    EXPECT_EQ(pi0.scalar_type(), torch::kFloat32);
    const double first = learner.update(batch).critic_loss;
    double last = first;
    for (int i = 0; i < 60; ++i) last = learner.update(batch).critic_loss;
    EXPECT_TRUE(std::isfinite(last));
    EXPECT_LT(last, 0.5 * first) << "pixels " << pixels;
    for (const auto& p : learner.online()->parameters())
      EXPECT_EQ(p.scalar_type(), torch::kFloat32);
    // Evaluation in the mode: finite values, actions in range.
    const auto probe = learner.act_and_value(batch.obs);
    EXPECT_TRUE(torch::isfinite(probe.q).all().item<bool>());
    EXPECT_LE(probe.action.abs().max().item<float>(), 1.0f);
  }
  // And the difference from fp32 is bfloat16-sized: visible, but small.
  torch::manual_seed(4);
  const auto batch = random_batch(16, 5, 2);
  LearnerConfig lc = libtorch_config();
  Learner exact(state_net(true), lc);
  lc.precision = agent::Precision::BF16;
  Learner low(state_net(true), lc);
  low.online()->copy_from(*exact.online());
  low.sync_target();
  const auto qe = exact.compute_terms(batch).q_a, ql = low.compute_terms(batch).q_a;
  const double diff = (qe - ql).abs().max().item<double>(), scale = qe.abs().max().item<double>();
  EXPECT_GT(diff, 0.0);
  EXPECT_LT(diff, 0.05 * scale + 1e-3);
}

TEST(Learner, SameSeedSameUpdates) {
  const auto run = [] {
    torch::manual_seed(6);
    Learner learner(state_net(true), libtorch_config());
    torch::manual_seed(7);
    const auto batch = random_batch(32, 5, 2);
    double s = 0;
    for (int i = 0; i < 5; ++i) s += learner.update(batch).critic_loss;
    return std::make_pair(s, learner.online()->parameters()[0].clone());
  };
  const auto a = run(), b = run();
  EXPECT_EQ(a.first, b.first);
  EXPECT_TRUE(torch::equal(a.second, b.second));
}

TEST(Learner, RejectsBadHyperParameters) {
  LearnerConfig lc = libtorch_config();
  lc.actor_lr = 0;
  EXPECT_THROW(Learner(state_net(true), lc), Error);
  lc.actor_lr = 1e-3;
  lc.gamma = 1.5;
  EXPECT_THROW(Learner(state_net(true), lc), Error);
}

// Eq. (1) is computed from the frozen copies: after updates without a sync, y is
// r + gamma (1 - terminated) Q-(s', pi-(s')) of the target networks, not of the online ones.
TEST(Learner, CriticTargetUsesTheTargetNetworks) {
  for (bool consolidated : {true, false}) {
    torch::manual_seed(11);
    LearnerConfig lc = libtorch_config();
    lc.actor_lr = lc.critic_lr = 1e-2;
    lc.gamma = 0.9;
    Learner learner(state_net(consolidated), lc);
    const auto batch = random_batch(16, 5, 2);
    for (int i = 0; i < 5; ++i) learner.update(random_batch(16, 5, 2));
    const auto by_hand = [&](nn::ActorCritic& net) {
      torch::NoGradGuard no_grad;
      const auto f = net->features(batch.next_obs);
      const auto next_q = net->q(f.critic, net->pi(f.actor));
      return batch.reward + 0.9 * (1 - batch.terminated) * next_q;
    };
    const auto y = learner.compute_terms(batch).y;
    EXPECT_TRUE(torch::allclose(y, by_hand(learner.target()), 1e-6, 1e-6));
    EXPECT_FALSE(torch::allclose(y, by_hand(learner.online()), 1e-4, 1e-4));  // they differ
    // A terminal sample's target is its reward.
    const auto term = batch.terminated.squeeze(1) > 0.5;
    ASSERT_GT(term.sum().item<int>(), 0);
    EXPECT_TRUE(torch::equal(y.squeeze(1).index({term}), batch.reward.squeeze(1).index({term})));
  }
}

// Q(s, a) of the online critic, evaluated by hand.
torch::Tensor q_of(Learner& learner, const torch::Tensor& obs, const torch::Tensor& a) {
  torch::NoGradGuard no_grad;
  return learner.online()->q(learner.online()->features(obs).critic, a);
}

// G and H use dQ/da at a = pi(s): it equals a central finite difference of Q(s, .) there, and
// q_pi is Q(s, pi(s)).
TEST(Learner, ActionGradientIsTheFiniteDifferenceOfQAtPi) {
  for (auto rule : {ActorRule::Gradient, ActorRule::Hybrid}) {
    for (bool consolidated : {true, false}) {
      torch::manual_seed(12);
      LearnerConfig lc = libtorch_config();
      lc.rule = rule;
      Learner learner(state_net(consolidated), lc);
      const auto batch = random_batch(32, 5, 2);
      const auto t = learner.compute_terms(batch);
      const auto pi = t.pi.detach();
      EXPECT_TRUE(torch::allclose(t.q_pi, q_of(learner, batch.obs, pi), 1e-6, 1e-7));
      // The difference quotient in float64 on a copy of the critic, with a step small enough
      // not to straddle a leaky ReLU's kink.
      nn::ActorCritic dbl(learner.online()->config());
      dbl->to(torch::kFloat64);
      dbl->copy_from(*learner.online());
      const auto obs = batch.obs.to(torch::kFloat64);
      const auto pi64 = pi.to(torch::kFloat64);
      const auto q64 = [&](const torch::Tensor& a) {
        torch::NoGradGuard no_grad;
        return dbl->q(dbl->features(obs).critic, a);
      };
      const double h = 1e-6;
      torch::Tensor fd = torch::zeros_like(pi64);
      for (int i = 0; i < 2; ++i) {
        auto e = torch::zeros_like(pi64);
        e.select(1, i).fill_(h);
        fd.select(1, i).copy_(((q64(pi64 + e) - q64(pi64 - e)) / (2 * h)).squeeze(1));
      }
      ASSERT_TRUE(t.dq_da.defined());
      const double scale = fd.abs().max().item<double>();
      ASSERT_GT(scale, 1e-3);
      EXPECT_LT((t.dq_da.to(torch::kFloat64) - fd).abs().max().item<double>(), 1e-4 * scale);
      // And it is what the rule used: all of deltaA for G, the samples with q_a <= q_pi for H.
      const auto g_rows = rule == ActorRule::Gradient ? torch::ones({32}, torch::kBool)
                                                      : (t.q_a <= t.q_pi).squeeze(1).detach();
      ASSERT_GT(g_rows.sum().item<int>(), 0);
      EXPECT_TRUE(torch::equal(t.delta_a.index({g_rows}), t.dq_da.index({g_rows})));
    }
  }
}

// The Adam state (first moment) an optimiser keeps for parameter p; undefined if none.
torch::Tensor adam_first_moment(torch::optim::Adam& opt, const torch::Tensor& p) {
  const auto it = opt.state().find(cdacn::nn::optim_state_key(opt, p));
  if (it == opt.state().end()) return {};
  return static_cast<torch::optim::AdamParamState&>(*it->second).exp_avg();
}

struct TorsoGradients {
  std::unique_ptr<Learner> learner;
  std::vector<torch::Tensor> torso, critic_head, actor_loss_on_torso, critic_loss_on_torso,
      critic_loss_on_critic_head, before;
};

// One update of a consolidated network (routing both) in `mode`, with every gradient taken
// one loss at a time beforehand, at the same parameters.
// LibTorch's path by default: these tests read its .grad; the fused learner (which sets none)
// has its own test below and tests/agent/fused_learner_test.cpp.
TorsoGradients one_update(TorsoUpdate mode, double actor_lr = 1e-4, double critic_lr = 1e-3,
                          Implementation impl = Implementation::LibTorch) {
  torch::manual_seed(13);
  LearnerConfig lc;  // implementation from the parameter
  lc.implementation = impl;
  lc.torso_update = mode;
  lc.actor_lr = actor_lr;
  lc.critic_lr = critic_lr;
  lc.rule = ActorRule::Sample;
  TorsoGradients g;
  g.learner = std::make_unique<Learner>(state_net(true), lc);
  Learner& learner = *g.learner;
  const auto batch = random_batch(32, 5, 2);
  for (const auto& item : learner.online()->named_parameters()) {
    if (item.key().rfind("torso.", 0) == 0) g.torso.push_back(item.value());
    if (item.key().rfind("critic.", 0) == 0) g.critic_head.push_back(item.value());
  }
  const auto t = learner.compute_terms(batch);
  g.actor_loss_on_torso = torch::autograd::grad({t.actor_loss}, g.torso, {}, true);
  g.critic_loss_on_torso = torch::autograd::grad({t.critic_loss}, g.torso, {}, true);
  g.critic_loss_on_critic_head = torch::autograd::grad({t.critic_loss}, g.critic_head);
  for (const auto& p : g.torso) g.before.push_back(p.detach().clone());
  learner.update(batch);
  return g;
}

TEST(Learner, SummedTorsoUpdateTakesTheSumOfBothGradientsInTheCriticsAdam) {
  const auto g = one_update(TorsoUpdate::Summed);
  Learner* learner = g.learner.get();
  EXPECT_FALSE(learner->torso_in_both_optimizers());
  for (std::size_t i = 0; i < g.torso.size(); ++i) {
    const auto sum = g.actor_loss_on_torso[i] + g.critic_loss_on_torso[i];
    EXPECT_TRUE(torch::allclose(g.torso[i].grad(), sum, 1e-5, 1e-8)) << i;
    // Only the critic's Adam holds the torso: its first moment is (1 - beta1) * the sum.
    EXPECT_FALSE(adam_first_moment(learner->actor_optimizer(), g.torso[i]).defined());
    EXPECT_TRUE(torch::allclose(adam_first_moment(learner->critic_optimizer(), g.torso[i]),
                                0.1 * sum, 1e-5, 1e-9));
  }
}

// One two-Adam update with distinct step sizes (so each step is identifiable): each Adam's
// first moment is 0.1 times its own loss's gradient, to rtol and atol_abs + atol_rel * the
// gradient's largest entry. Adam's first step moves a coordinate by lr * g / |g|
// (bias-corrected, eps 1e-8), so the torso moves by -(beta sign(dL_A) + alpha sign(dL_C))
// wherever both gradients are clear of eps; one Adam on the sum would give
// -alpha sign(dL_A + dL_C).
void expect_each_adam_took_its_own_loss(Implementation impl, double rtol, double atol_abs,
                                        double atol_rel) {
  const double beta = 1e-4, alpha = 1e-3;
  const auto g = one_update(TorsoUpdate::TwoAdam, beta, alpha, impl);
  Learner* learner = g.learner.get();
  EXPECT_TRUE(learner->torso_in_both_optimizers());
  EXPECT_EQ(learner->fused(), impl == Implementation::Fused);
  const auto close = [&](const torch::Tensor& m, const torch::Tensor& grad) {
    return torch::allclose(m, 0.1 * grad, rtol,
                           atol_abs + atol_rel * grad.abs().max().item<double>());
  };
  std::int64_t checked = 0;
  for (std::size_t i = 0; i < g.torso.size(); ++i) {
    const auto ga = g.actor_loss_on_torso[i], gc = g.critic_loss_on_torso[i];
    ASSERT_GT(ga.abs().sum().item<double>(), 0.0);
    EXPECT_TRUE(close(adam_first_moment(learner->actor_optimizer(), g.torso[i]), ga)) << i;
    EXPECT_TRUE(close(adam_first_moment(learner->critic_optimizer(), g.torso[i]), gc)) << i;
    const auto clear = (ga.abs() > 1e-5) & (gc.abs() > 1e-5);
    const auto expected = -(beta * ga.sign() + alpha * gc.sign());
    const auto moved = g.torso[i].detach() - g.before[i];
    EXPECT_TRUE(torch::allclose(moved.index({clear}), expected.index({clear}), 1e-3, 1e-9)) << i;
    checked += clear.sum().item<std::int64_t>();
  }
  EXPECT_GT(checked, 100);
}

TEST(Learner, TwoAdamTorsoUpdateGivesEachAdamOnlyItsOwnLoss) {
  expect_each_adam_took_its_own_loss(Implementation::LibTorch, 1e-5, 1e-10, 0);
}

// The same in the fused learner, which keeps no .grad; its sums run in another order, so the
// moments agree to rounding.
TEST(Learner, FusedTwoAdamTorsoUpdateGivesEachAdamOnlyItsOwnLoss) {
  expect_each_adam_took_its_own_loss(Implementation::Fused, 1e-4, 0, 1e-5);
}

// Several two-Adam updates: each Adam keeps its own moments for the shared torso across steps
// (one reset or shared between them would pass a one-update test). Adam is written out here
// (torch's update: bias-corrected m / (sqrt(v-hat) + eps)) and run beside the learner on each
// loss's own torso gradient; after every update the learner's moments and torso match it.
TEST(Learner, TwoAdamTorsoMomentsAccumulateSeparatelyOverUpdates) {
  const double lr_a = 1e-4, lr_c = 1e-3, b1 = 0.9, b2 = 0.999, eps = 1e-8;
  torch::manual_seed(21);
  LearnerConfig lc = libtorch_config();
  lc.torso_update = TorsoUpdate::TwoAdam;
  lc.actor_lr = lr_a;
  lc.critic_lr = lr_c;
  lc.rule = ActorRule::Gradient;
  Learner learner(state_net(true), lc);
  std::vector<torch::Tensor> torso;
  for (const auto& item : learner.online()->named_parameters())
    if (item.key().rfind("torso.", 0) == 0) torso.push_back(item.value());
  ASSERT_FALSE(torso.empty());
  struct Moments {
    torch::Tensor m, v;
  };
  std::vector<Moments> actor(torso.size()), critic(torso.size());
  for (std::size_t i = 0; i < torso.size(); ++i)
    actor[i] = critic[i] = {torch::zeros_like(torso[i]), torch::zeros_like(torso[i])};
  const auto adam = [&](Moments& s, const torch::Tensor& g, double lr, int t) {
    s.m = b1 * s.m + (1 - b1) * g;
    s.v = b2 * s.v + (1 - b2) * g * g;
    const double c1 = 1 - std::pow(b1, t), c2 = 1 - std::pow(b2, t);
    return lr / c1 * s.m / (s.v.sqrt() / std::sqrt(c2) + eps);
  };
  for (int t = 1; t <= 4; ++t) {
    const auto batch = random_batch(32, 5, 2);
    const auto terms = learner.compute_terms(batch);
    const auto ga = torch::autograd::grad({terms.actor_loss}, torso, {}, true);
    const auto gc = torch::autograd::grad({terms.critic_loss}, torso);
    std::vector<torch::Tensor> expected;
    for (std::size_t i = 0; i < torso.size(); ++i)
      expected.push_back(torso[i].detach() - adam(actor[i], ga[i], lr_a, t) -
                         adam(critic[i], gc[i], lr_c, t));
    learner.update(batch);
    for (std::size_t i = 0; i < torso.size(); ++i) {
      EXPECT_TRUE(torch::allclose(adam_first_moment(learner.actor_optimizer(), torso[i]),
                                  actor[i].m, 1e-5, 1e-10))
          << "update " << t << " actor's moment " << i;
      EXPECT_TRUE(torch::allclose(adam_first_moment(learner.critic_optimizer(), torso[i]),
                                  critic[i].m, 1e-5, 1e-10))
          << "update " << t << " critic's moment " << i;
      EXPECT_TRUE(torch::allclose(torso[i].detach(), expected[i], 1e-5, 1e-8))
          << "update " << t << " torso " << i;
    }
  }
}

TEST(Learner, TheCriticHeadNeverReceivesAnActorGradient) {
  for (auto mode : {TorsoUpdate::TwoAdam, TorsoUpdate::Summed}) {
    const auto g = one_update(mode);
    for (std::size_t i = 0; i < g.critic_head.size(); ++i)
      EXPECT_TRUE(
          torch::allclose(g.critic_head[i].grad(), g.critic_loss_on_critic_head[i], 1e-6, 1e-9))
          << to_string(mode) << " " << i;
  }
}

TEST(Learner, TorsoUpdateModeOnlyMattersForASharedTorsoTrainedByBoth) {
  for (auto routing : {nn::TorsoRouting::CriticOnly, nn::TorsoRouting::ActorOnly}) {
    Learner l(state_net(true, routing), libtorch_config());
    EXPECT_FALSE(l.torso_in_both_optimizers());
  }
  Learner separate(state_net(false), libtorch_config());
  EXPECT_FALSE(separate.torso_in_both_optimizers());
  EXPECT_EQ(parse_torso_update("two-adam"), TorsoUpdate::TwoAdam);
  EXPECT_EQ(parse_torso_update("summed"), TorsoUpdate::Summed);
  EXPECT_EQ(to_string(TorsoUpdate::TwoAdam), "two-adam");
  EXPECT_THROW(parse_torso_update("adam"), Error);
}

// Acting with separate networks runs the actor's torso only: the critic's torso may hold
// anything (here NaN) without changing pi(s).
TEST(Networks, ActingRunsOnlyTheActorsPath) {
  torch::manual_seed(14);
  nn::ActorCritic net(state_net(false));
  const auto obs = torch::randn({4, 5});
  const auto before = net->act(obs);
  {
    torch::NoGradGuard no_grad;
    for (const auto& item : net->named_parameters())
      if (item.key().rfind("critic_torso.", 0) == 0) item.value().fill_(NAN);
  }
  const auto after = net->act(obs);
  EXPECT_TRUE(torch::equal(before, after));
  EXPECT_TRUE(torch::isfinite(after).all().item<bool>());
}

}  // namespace
}  // namespace cdacn::agent
