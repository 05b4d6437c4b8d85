// DDPG and TD3 as switches of the one learner (docs/baselines.md): the soft target
// update, twin critics and the clipped double-Q target, target-policy smoothing bounds, the
// delayed policy update, critic weight decay, and the presets and names.
#include <gtest/gtest.h>

#include "agent/learner.hpp"
#include "core/error.hpp"
#include "train/presets.hpp"
#include "train/train_config.hpp"

namespace cdacn::agent {
namespace {

nn::NetConfig state_net(bool consolidated, int critics) {
  nn::NetConfig c;
  c.obs_dim = 3;
  c.action_dim = 1;
  c.consolidated = consolidated;
  c.twin_critics = critics == 2;
  return c;
}

TrainBatch batch(std::int64_t b) {
  TrainBatch t;
  t.obs = torch::randn({b, 3});
  t.next_obs = torch::randn({b, 3});
  t.action = torch::rand({b, 1}) * 2 - 1;
  t.reward = torch::randn({b, 1});
  t.terminated = torch::zeros({b, 1});
  return t;
}

std::vector<torch::Tensor> snapshot(const std::vector<torch::Tensor>& ps) {
  std::vector<torch::Tensor> out;
  for (const auto& p : ps) out.push_back(p.detach().clone());
  return out;
}
bool same(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!torch::equal(a[i], b[i])) return false;
  return true;
}

TEST(SoftUpdate, BlendsEveryParameterByTau) {
  nn::ActorCritic target(state_net(false, 2)), online(state_net(false, 2));
  {
    torch::NoGradGuard g;
    for (auto& p : target->parameters()) p.fill_(2.0);
    for (auto& p : online->parameters()) p.fill_(10.0);
  }
  target->blend_from(*online, 0.25);  // 0.75 * 2 + 0.25 * 10 = 4
  for (const auto& p : target->parameters())
    EXPECT_TRUE(torch::allclose(p, torch::full_like(p, 4.0)));
  target->blend_from(*online, 1.0);  // tau 1 is the hard copy
  for (const auto& p : target->parameters())
    EXPECT_TRUE(torch::equal(p, torch::full_like(p, 10.0)));
  EXPECT_THROW(target->blend_from(*online, 0.0), Error);
  EXPECT_THROW(target->blend_from(*online, 1.5), Error);
  nn::ActorCritic single(state_net(false, 1));
  EXPECT_THROW(single->blend_from(*online, 0.5), Error);  // architectures differ
}

TEST(TwinCritics, ClippedDoubleQIsTheElementwiseMinimum) {
  const auto q1 = torch::tensor({{1.0f}, {-2.0f}, {3.0f}});
  const auto q2 = torch::tensor({{0.5f}, {-1.0f}, {3.0f}});
  EXPECT_TRUE(torch::equal(clipped_double_q(q1, q2), torch::tensor({{0.5f}, {-2.0f}, {3.0f}})));
}

TEST(TwinCritics, NetworkHasASecondCriticOwnedByTheCriticOptimiser) {
  const auto count = [](const std::vector<torch::Tensor>& ps) {
    std::int64_t n = 0;
    for (const auto& p : ps) n += p.numel();
    return n;
  };
  for (bool consolidated : {true, false}) {
    nn::ActorCritic one(state_net(consolidated, 1)), two(state_net(consolidated, 2));
    // A critic head: (256 + 1) * 128 + 128 + 128 + 1; separate also a torso 3 * 256 + 256.
    const std::int64_t head = 257 * 128 + 128 + 129, torso = 3 * 256 + 256;
    EXPECT_EQ(nn::parameter_count(*two) - nn::parameter_count(*one),
              head + (consolidated ? 0 : torso));
    EXPECT_EQ(count(two->actor_parameters()) + count(two->critic_parameters()),
              nn::parameter_count(*two));
    EXPECT_EQ(count(two->actor_parameters()), count(one->actor_parameters()));
    const auto f = two->features(torch::randn({4, 3}));
    EXPECT_EQ(two->q2(f.critic2, torch::zeros({4, 1})).sizes(), (std::vector<std::int64_t>{4, 1}));
    EXPECT_THROW(one->q2(f.critic, torch::zeros({4, 1})), Error);
  }
  // A third critic cannot be asked for: NetConfig::twin_critics is a switch, not a count.
  EXPECT_EQ(state_net(true, 2).critics(), 2);
  EXPECT_EQ(state_net(true, 1).critics(), 1);
}

TEST(TwinCritics, TargetUsesTheSmallerTargetCriticAndBothCriticsLearn) {
  torch::manual_seed(1);
  LearnerConfig cfg;
  cfg.gamma = 0.9;
  Learner learner(state_net(false, 2), cfg);
  const TrainBatch b = batch(8);
  const auto t = learner.compute_terms(b);
  torch::NoGradGuard g;
  auto& tg = learner.target();
  const auto next = tg->features(b.next_obs);
  const auto a = tg->pi(next.actor);
  const auto expected = b.reward + 0.9 * torch::min(tg->q(next.critic, a), tg->q2(next.critic2, a));
  EXPECT_TRUE(torch::allclose(t.y, expected));
  EXPECT_FALSE(torch::allclose(tg->q(next.critic, a), tg->q2(next.critic2, a)));  // independent
  const auto expected_loss = 0.5 * (t.y - t.q_a).pow(2).mean() + 0.5 * (t.y - t.q2_a).pow(2).mean();
  EXPECT_NEAR(t.critic_loss.item<double>(), expected_loss.item<double>(), 1e-6);
}

TEST(TargetSmoothing, NoiseIsClippedAndActionsStayInRange) {
  // Hand cases: pi 0.9 + clip(0.7, 0.5) = 1.4 -> 1; pi 0 + clip(-0.7) = -0.5; 0.2 + 0.1 = 0.3.
  const auto pi = torch::tensor({{0.9f}, {0.0f}, {0.2f}});
  const auto noise = torch::tensor({{0.7f}, {-0.7f}, {0.1f}});
  EXPECT_TRUE(torch::allclose(smoothed_target_action(pi, noise, 0.5),
                              torch::tensor({{1.0f}, {-0.5f}, {0.3f}})));
  const auto big_pi = torch::rand({1000, 2}) * 2 - 1;
  const auto s = smoothed_target_action(big_pi, torch::randn({1000, 2}) * 3, 0.2);
  EXPECT_LE((s - big_pi).abs().max().item<float>(), 0.2f + 1e-6f);
  EXPECT_LE(s.abs().max().item<float>(), 1.0f);
}

TEST(TargetSmoothing, ChangesTheTargetAndIsSeeded) {
  torch::manual_seed(2);
  LearnerConfig cfg;
  cfg.target_noise = 0.2;
  cfg.seed = 11;
  Learner a(state_net(false, 1), cfg);
  torch::manual_seed(2);
  Learner b(state_net(false, 1), cfg);
  cfg.target_noise = 0;
  torch::manual_seed(2);
  Learner plain(state_net(false, 1), cfg);
  const TrainBatch tb = batch(16);
  const auto ya = a.compute_terms(tb).y, yb = b.compute_terms(tb).y;
  EXPECT_TRUE(torch::equal(ya, yb));  // same noise seed, same target
  EXPECT_FALSE(torch::allclose(ya, plain.compute_terms(tb).y));
}

TEST(DelayedPolicy, ActorAndSoftTargetUpdateOnEveryDthStep) {
  EXPECT_FALSE(policy_update_due(1, 2));
  EXPECT_TRUE(policy_update_due(2, 2));
  EXPECT_FALSE(policy_update_due(3, 2));
  EXPECT_TRUE(policy_update_due(3, 3));
  EXPECT_TRUE(policy_update_due(1, 1));
  torch::manual_seed(3);
  LearnerConfig cfg;
  cfg.actor_lr = cfg.critic_lr = 1e-3;
  cfg.policy_delay = 2;
  cfg.tau = 0.005;
  Learner l(state_net(false, 2), cfg);
  const TrainBatch tb = batch(16);
  auto actor0 = snapshot(l.online()->actor_parameters());
  auto critic0 = snapshot(l.online()->critic_parameters());
  auto target0 = snapshot(l.target()->parameters());
  const auto s1 = l.update(tb);
  EXPECT_FALSE(s1.actor_updated);
  EXPECT_EQ(s1.actor_loss, 0.0);
  EXPECT_TRUE(same(actor0, snapshot(l.online()->actor_parameters())));
  EXPECT_FALSE(same(critic0, snapshot(l.online()->critic_parameters())));
  EXPECT_TRUE(same(target0, snapshot(l.target()->parameters())));  // no soft update yet
  const auto s2 = l.update(tb);
  EXPECT_TRUE(s2.actor_updated);
  EXPECT_FALSE(same(actor0, snapshot(l.online()->actor_parameters())));
  EXPECT_FALSE(same(target0, snapshot(l.target()->parameters())));
  EXPECT_EQ(l.updates(), 2);
}

TEST(Baselines, CriticWeightDecayAndBadSwitches) {
  LearnerConfig cfg;
  cfg.critic_weight_decay = 0.01;
  Learner l(state_net(false, 1), cfg);
  const auto& opts = static_cast<const torch::optim::AdamOptions&>(
      l.critic_optimizer().param_groups()[0].options());
  EXPECT_EQ(opts.weight_decay(), 0.01);
  const auto& actor_opts = static_cast<const torch::optim::AdamOptions&>(
      l.actor_optimizer().param_groups()[0].options());
  EXPECT_EQ(actor_opts.weight_decay(), 0.0);
  for (auto broken :
       {+[](LearnerConfig& c) { c.tau = -0.1; }, +[](LearnerConfig& c) { c.policy_delay = 0; },
        +[](LearnerConfig& c) { c.target_noise = -1; }}) {
    LearnerConfig c;
    broken(c);
    EXPECT_THROW(Learner(state_net(false, 1), c), Error);
  }
}

TEST(Baselines, PresetsCarryThePapersSwitchesAndNames) {
  const auto ddpg = train::preset("ddpg");
  EXPECT_EQ(ddpg.variant().to_string(), "DDPG");
  EXPECT_EQ(ddpg.exploration.kind, Exploration::OrnsteinUhlenbeck);
  EXPECT_EQ(ddpg.learner.tau, 0.001);
  EXPECT_FALSE(ddpg.net.twin_critics);
  EXPECT_EQ(ddpg.learner.policy_delay, 1);
  EXPECT_EQ(ddpg.learner.actor_lr, 1e-4);  // the paper's, a tenth of the critic's
  EXPECT_EQ(ddpg.learner.critic_lr, 1e-3);
  const auto td3 = train::preset("td3");
  EXPECT_EQ(td3.variant().to_string(), "TD3");
  EXPECT_TRUE(td3.net.twin_critics);
  EXPECT_EQ(td3.learner.policy_delay, 2);
  EXPECT_EQ(td3.learner.target_noise, 0.2);
  EXPECT_EQ(td3.learner.target_noise_clip, 0.5);
  EXPECT_EQ(td3.learner.tau, 0.005);
  EXPECT_EQ(td3.exploration.kind, Exploration::Gaussian);
  EXPECT_EQ(td3.net_config(3, 1).critics(), 2);
  EXPECT_EQ(td3.learner_config().policy_delay, 2);
  td3.validate();
  ddpg.validate();
  train::TrainConfig t = td3;
  t.learner.rule = ActorRule::Sample;
  t.net.consolidated = true;
  EXPECT_EQ(t.variant().to_string(), "C-TD3-S");
  train::TrainConfig never = train::preset("acrobot-state");
  never.set("agent.target_period", "0");
  EXPECT_THROW(never.validate(), Error);  // targets would never move
  never.set("agent.tau", "0.01");
  never.validate();
  EXPECT_EQ(never.variant().to_string(), "C-DDPG");
  EXPECT_THROW(never.set("agent.exploration", "boltzmann"), Error);
}

}  // namespace
}  // namespace cdacn::agent
