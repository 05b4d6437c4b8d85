// The learner's shared concepts each have one home, and these tests hold every user to it:
//   - the shared-torso predicate (agent/torso_update.hpp) against the Learner's optimisers, the
//     run's variant name ("-summed"), and the bench's FLOP count and per-layer accounting;
//   - the rule's needs (agent/actor_rules.hpp: Q at pi, dQ/da) against both update backends'
//     flags, LibTorch's terms, and the bench's count of critic passes;
//   - the backend table (agent/update_backend.cpp) against each backend's unsupported_reason.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "agent/fused_learner.hpp"
#include "agent/learner.hpp"
#include "agent/libtorch_learner.hpp"
#include "agent/update_backend.hpp"
#include "bench/bench.hpp"
#include "core/error.hpp"
#include "nn/dense.hpp"
#include "nn/layer_shapes.hpp"
#include "train/presets.hpp"
#include "train/train_config.hpp"

namespace cdacn::agent {
namespace {

// Every rule of the name table, so that a new rule is checked here without an edit.
std::vector<ActorRule> all_rules() {
  std::vector<ActorRule> rules;
  for (const std::string& name : actor_rule_names().labels())
    rules.push_back(parse_actor_rule(name));
  return rules;
}
const std::vector<nn::TorsoRouting> kRoutings{nn::TorsoRouting::Both, nn::TorsoRouting::CriticOnly,
                                              nn::TorsoRouting::ActorOnly};
constexpr std::int64_t kObs = 6, kActions = 1;

train::TrainConfig state_config(bool consolidated, nn::TorsoRouting routing, TorsoUpdate mode,
                                ActorRule rule) {
  train::TrainConfig c = train::preset("acrobot-state");
  c.net.consolidated = consolidated;
  c.net.routing = routing;
  c.learner.torso_update = mode;
  c.learner.rule = rule;
  return c;
}

int per_iteration(const std::vector<bench::LayerTiming>& rows, const std::string& layer,
                  const std::string& pass) {
  for (const auto& r : rows)
    if (r.layer == layer && r.pass == pass) return r.per_iteration;
  ADD_FAILURE() << "no row " << layer << " " << pass;
  return -1;
}

// The parts of a built learner, as the Learner hands them to its backend.
LearnerParts parts_of(Learner& l) {
  return {*l.online(),          *l.target(), l.actor_optimizer(), l.critic_optimizer(),
          l.online()->config(), l.config(),  l.noise_rng(),       l.torso_in_both_optimizers()};
}

// consolidated x routing x torso update x rule: the predicate is "consolidated, routing both"
// (and "two Adams" for the optimisers), and every user agrees with it.
TEST(SharedTorsoPredicate, EveryUserAgreesAcrossTheCrossProduct) {
  int shared = 0;
  for (const bool consolidated : {true, false}) {
    for (const nn::TorsoRouting routing : kRoutings) {
      for (const TorsoUpdate mode : {TorsoUpdate::TwoAdam, TorsoUpdate::Summed}) {
        for (const ActorRule rule : all_rules()) {
          const train::TrainConfig c = state_config(consolidated, routing, mode, rule);
          const nn::NetConfig net = c.net_config(kObs, kActions);
          const std::string what = (consolidated ? "consolidated " : "separate ") +
                                   nn::to_string(routing) + " " + to_string(mode) + " " +
                                   to_string(rule);
          const bool both = shared_torso_trained_by_both(net);
          const bool in_both = shared_torso_in_both_optimizers(net, mode);
          EXPECT_EQ(both, consolidated && routing == nn::TorsoRouting::Both) << what;
          EXPECT_EQ(in_both, both && mode == TorsoUpdate::TwoAdam) << what;
          shared += in_both;

          // The Learner: the flag, and the shared torso in the actor's Adam too.
          LearnerConfig lc = c.learner_config();
          lc.implementation = Implementation::LibTorch;
          Learner learner(net, lc);
          EXPECT_EQ(learner.torso_in_both_optimizers(), in_both) << what;
          const std::size_t torso = learner.online()->shared_torso_parameters().size();
          const std::size_t actor_params =
              learner.online()->actor_parameters().size() + (in_both ? torso : 0);
          EXPECT_EQ(learner.actor_optimizer().param_groups()[0].params().size(), actor_params)
              << what;

          // The run's name: "-summed" exactly where one Adam on the sum differs from the thesis.
          const bool summed = both && mode == TorsoUpdate::Summed;
          EXPECT_EQ(c.variant().summed, summed) << what;
          EXPECT_EQ(c.variant().to_string().ends_with("-summed"), summed) << what;

          // The bench: the torso is backpropagated twice exactly where it is in both optimisers
          // (separate torsos once each), and the FLOP count changes with the mode only there.
          const auto rows = bench::layer_timings(c, kObs, kActions, 1, 1);
          EXPECT_EQ(per_iteration(rows, "torso.0", "weight gradient"),
                    consolidated ? (in_both ? 2 : 1) : 2)
              << what;
          train::TrainConfig other = c;
          other.learner.torso_update =
              mode == TorsoUpdate::TwoAdam ? TorsoUpdate::Summed : TorsoUpdate::TwoAdam;
          EXPECT_EQ(bench::iteration_flops(c, kObs, kActions) !=
                        bench::iteration_flops(other, kObs, kActions),
                    both)
              << what;
        }
      }
    }
  }
  // Consolidated, both, two-adam: one per rule.
  EXPECT_EQ(shared, static_cast<int>(all_rules().size()));
}

// The thesis's rules (section VII.A-D): S compares Q(s, pi) with Q(s, a) (eq. 2), TD reads
// deltaC only (eq. 3), G is dQ/da at pi (eq. 4), H both (eq. 5).
TEST(RuleNeeds, TheThesisRulesReadWhatTheirEquationsRead) {
  EXPECT_TRUE(needs_q_at_pi(ActorRule::Sample));
  EXPECT_FALSE(needs_action_gradient(ActorRule::Sample));
  EXPECT_FALSE(needs_q_at_pi(ActorRule::TemporalDifference));
  EXPECT_FALSE(needs_action_gradient(ActorRule::TemporalDifference));
  EXPECT_TRUE(needs_q_at_pi(ActorRule::Gradient));
  EXPECT_TRUE(needs_action_gradient(ActorRule::Gradient));
  EXPECT_TRUE(needs_q_at_pi(ActorRule::Hybrid));
  EXPECT_TRUE(needs_action_gradient(ActorRule::Hybrid));
}

// Every rule's needs, against both backends (their flags, and LibTorch's terms: Q(s, pi) and
// dQ/da are computed exactly where the rule reads them) and the bench's critic passes.
TEST(RuleNeeds, BothBackendsAndTheBenchFollowTheRuleFunctions) {
  const train::TrainConfig td = state_config(true, nn::TorsoRouting::Both, TorsoUpdate::TwoAdam,
                                             ActorRule::TemporalDifference);
  const double critic_macs = static_cast<double>(
      nn::find_part(nn::layer_shapes(td.net_config(kObs, kActions)), "critic").macs());
  for (const ActorRule rule : all_rules()) {
    const std::string what = to_string(rule);
    const bool q_at_pi = needs_q_at_pi(rule), dq_da = needs_action_gradient(rule);
    EXPECT_TRUE(!dq_da || q_at_pi) << what << ": dQ/da at pi needs the pass at pi";

    const train::TrainConfig c =
        state_config(true, nn::TorsoRouting::Both, TorsoUpdate::TwoAdam, rule);
    const nn::NetConfig net = c.net_config(kObs, kActions);
    for (const Implementation impl : {Implementation::LibTorch, Implementation::Fused}) {
      LearnerConfig lc = c.learner_config();
      lc.implementation = impl;
      Learner learner(net, lc);
      const auto backend = make_update_backend(parts_of(learner));
      EXPECT_EQ(backend->implementation(), impl);
      EXPECT_EQ(backend->evaluates_q_at_pi(), q_at_pi) << what << " " << to_string(impl);
      EXPECT_EQ(backend->takes_action_gradient(), dq_da) << what << " " << to_string(impl);
    }

    torch::manual_seed(1);
    LearnerConfig lc = c.learner_config();
    lc.implementation = Implementation::LibTorch;
    Learner learner(net, lc);
    TrainBatch b;
    b.obs = torch::randn({8, kObs});
    b.next_obs = torch::randn({8, kObs});
    b.action = torch::rand({8, kActions}) * 2 - 1;
    b.reward = torch::randn({8, 1});
    b.terminated = torch::zeros({8, 1});
    const auto t = learner.compute_terms(b);
    EXPECT_EQ(t.q_pi.defined(), q_at_pi) << what;
    EXPECT_EQ(t.dq_da.defined(), dq_da) << what;
    EXPECT_TRUE(t.delta_a.defined()) << what;

    // The bench: three critic forwards with Q at pi (target, Q(s, a), Q(s, pi)), two without;
    // a second input gradient of the critic head for dQ/da; and the FLOP count by as much.
    const auto rows = bench::layer_timings(c, kObs, kActions, 1, 1);
    EXPECT_EQ(per_iteration(rows, "critic.0", "forward"), q_at_pi ? 3 : 2) << what;
    EXPECT_EQ(per_iteration(rows, "critic.0", "input gradient"), dq_da ? 2 : 1) << what;
    const auto critic_passes = [](ActorRule r) {  // beyond the target's and Q(s, a)'s
      return (needs_q_at_pi(r) ? 1 : 0) + (needs_action_gradient(r) ? 1 : 0);
    };
    const double extra = 2.0 * critic_macs * static_cast<double>(c.replay.batch_size) *
                         (critic_passes(rule) - critic_passes(ActorRule::TemporalDifference));
    EXPECT_DOUBLE_EQ(bench::iteration_flops(c, kObs, kActions),
                     bench::iteration_flops(td, kObs, kActions) + extra)
        << what;
  }
}

// The backend table: `auto` takes the fused learner exactly where its unsupported_reason is
// empty (state or pixels, on every CPU), `libtorch` is always LibTorch's, and `fused` elsewhere
// is refused with the reason.
TEST(BackendTable, FusedExactlyWhereUnsupportedReasonIsEmpty) {
  int fused = 0, refused = 0;
  for (const bool pixels : {false, true}) {
    for (const Precision precision : {Precision::FP32, Precision::BF16}) {
      for (const bool twin : {false, true}) {
        for (const double noise : {0.0, 0.2}) {
          nn::NetConfig net;
          net.pixels = pixels;
          net.obs_dim = pixels ? 0 : kObs;
          net.action_dim = kActions;
          net.twin_critics = twin;
          LearnerConfig lc;
          lc.precision = precision;
          lc.target_noise = noise;
          const std::string what = std::string(pixels ? "pixels" : "state") + " " +
                                   to_string(precision) + (twin ? " twin" : "") +
                                   (noise > 0 ? " noise" : "");
          const std::string why = FusedLearner::unsupported_reason(net, lc);
          EXPECT_EQ(LibTorchLearner::unsupported_reason(net, lc), "") << what;
          const bool by_auto = why.empty();
          const Implementation expected =
              by_auto ? Implementation::Fused : Implementation::LibTorch;

          lc.implementation = Implementation::Auto;
          EXPECT_EQ(resolved_implementation(net, lc), expected) << what;
          {
            Learner learner(net, lc);
            EXPECT_EQ(learner.implementation(), expected) << what;
            EXPECT_EQ(learner.fused(), by_auto) << what;
          }
          lc.implementation = Implementation::LibTorch;
          EXPECT_EQ(resolved_implementation(net, lc), Implementation::LibTorch) << what;
          EXPECT_EQ(Learner(net, lc).implementation(), Implementation::LibTorch) << what;

          lc.implementation = Implementation::Fused;
          EXPECT_EQ(resolved_implementation(net, lc), Implementation::Fused) << what;
          if (why.empty()) {
            EXPECT_TRUE(Learner(net, lc).fused()) << what;
            ++fused;
            continue;
          }
          ++refused;
          try {
            Learner learner(net, lc);
            ADD_FAILURE() << what << ": no error";
          } catch (const Error& e) {
            EXPECT_EQ(std::string(e.what()), "learner implementation 'fused' cannot run " + why +
                                                 " (use auto or libtorch)")
                << what;
          }
        }
      }
    }
  }
  EXPECT_EQ(fused + refused, 16);
  EXPECT_EQ(fused, 2);  // state and pixels, fp32, one critic, no noise
}

}  // namespace
}  // namespace cdacn::agent
