// Learner micro-benchmarks (docs/benchmarks.md), on the same synthetic iteration as
// `cdacn bench` (src/bench/bench.cpp): act at batch 1, sample 32 from a filled replay memory,
// one critic + actor update, the target copy every C.
//   LearnerIteration/<observation>/<variant>/threads:<n>; Act/...; BetterSampleShare/...;
//   ActorDirection/...
// items_per_second is learner iterations per second of wall time (UseRealTime: with two
// intra-op threads CPU time would count both cores).
#include <benchmark/benchmark.h>

#include <torch/torch.h>

#include "agent/actor_rules.hpp"
#include "bench/bench.hpp"
#include "env/registry.hpp"
#include "train/trainer.hpp"

namespace {

void BM_LearnerIteration(benchmark::State& state, const std::string& observation,
                         const std::string& variant) {
  auto c = cdacn::bench::variant_config("acrobot", observation, variant);
  c.run.threads = state.range(0);
  cdacn::train::configure_compute(c);
  cdacn::bench::SyntheticLearner learner(c);
  learner.run(5);  // warm-up
  for (auto _ : state) learner.run(1);
  state.SetItemsProcessed(state.iterations());
}

// Acting at batch 1 (inference mode): `Learner::act`, which runs the actor's path only, against
// what acting cost while it ran every torso (`features()`, then the actor head): for separate
// networks that was a second, discarded conv stack per environment step.
//   Act/<observation>/<variant>/<actor-path|all-torsos>/threads:<n>
void BM_Act(benchmark::State& state, const std::string& observation, const std::string& variant,
            bool all_torsos) {
  auto c = cdacn::bench::variant_config("acrobot", observation, variant);
  c.run.threads = state.range(0);
  cdacn::train::configure_compute(c);
  const auto spec = cdacn::env::env_spec(c.run.env, c.env_settings);
  const std::int64_t obs_dim = static_cast<std::int64_t>(spec.observation.size());
  cdacn::agent::Learner learner(c.net_config(obs_dim, spec.action_dim), c.learner_config());
  const auto x = c.pixels() ? torch::randint(0, 256, {1, c.net.frames, 84, 84}, torch::kUInt8)
                            : torch::randn({1, obs_dim});
  const auto act = [&] {
    if (!all_torsos) return learner.act(x);
    c10::InferenceMode guard;
    return learner.online()->pi(learner.online()->features(x).actor);
  };
  for (int i = 0; i < 10; ++i) act();
  for (auto _ : state) benchmark::DoNotOptimize(act());
}

// metrics.csv's better_sample_fraction: what one actor update pays for it (the share of the
// minibatch where Q(s, a) > Q(s, pi(s)), from tensors the update has already computed), to
// set against a whole iteration (LearnerIteration above).
//   BetterSampleShare/<loop|tensor-ops>/batch:<n>: the function (a loop over float32) against
//   the four tensor ops it replaced, (q_a > q_pi).to(float64).mean().item()
void BM_BetterSampleShare(benchmark::State& state, bool tensor_ops) {
  torch::manual_seed(0);
  const auto q_a = torch::randn({state.range(0), 1});
  const auto q_pi = torch::randn({state.range(0), 1});
  for (auto _ : state)
    benchmark::DoNotOptimize(tensor_ops ? (q_a > q_pi).to(torch::kFloat64).mean().item<double>()
                                        : cdacn::agent::better_sample_share(q_a, q_pi));
}

//   ActorDirection/<rule>/<loops|tensor-ops>/batch:<n>: agent::actor_direction (eq. 2-5) on one
//   action dimension, the learners' call once per actor update, against the equation's tensor
//   ops (delta_sample, delta_td, delta_hybrid) it ran before; q_pi and dq_da are filled for
//   every rule (a rule ignores what it does not read).
void BM_ActorDirection(benchmark::State& state, cdacn::agent::ActorRule rule, bool tensor_ops) {
  using cdacn::agent::ActorRule;
  torch::manual_seed(0);
  const std::int64_t rows = state.range(0);
  cdacn::agent::RuleInputs in;
  in.q_a = torch::randn({rows, 1});
  in.q_pi = torch::randn({rows, 1});
  in.delta_c = torch::randn({rows, 1});
  in.a = torch::rand({rows, 1}) * 2 - 1;
  in.pi = torch::rand({rows, 1}) * 2 - 1;
  in.dq_da = torch::randn({rows, 1});
  const cdacn::agent::RuleGuards g;
  const auto by_ops = [&] {
    switch (rule) {
      case ActorRule::Sample:
        return cdacn::agent::delta_sample(in.q_a, in.q_pi, in.a, in.pi, g.secant_min_step);
      case ActorRule::TemporalDifference:
        return cdacn::agent::delta_td(in.delta_c, in.a, in.pi, g.td_min_norm);
      case ActorRule::Gradient: return cdacn::agent::delta_gradient(in.dq_da);
      case ActorRule::Hybrid:
        return cdacn::agent::delta_hybrid(in.q_a, in.q_pi, in.dq_da, in.a, in.pi,
                                          g.secant_min_step);
    }
    return torch::Tensor();
  };
  for (auto _ : state)
    benchmark::DoNotOptimize(tensor_ops ? by_ops() : cdacn::agent::actor_direction(rule, in, g));
}

const bool registered = [] {
  using cdacn::agent::ActorRule;
  for (const auto rule : {ActorRule::Sample, ActorRule::TemporalDifference, ActorRule::Hybrid})
    for (bool tensor_ops : {false, true})
      benchmark::RegisterBenchmark((std::string("ActorDirection/") + cdacn::agent::to_string(rule) +
                                    (tensor_ops ? "/tensor-ops" : "/loops"))
                                       .c_str(),
                                   BM_ActorDirection, rule, tensor_ops)
          ->ArgName("batch")
          ->Arg(32)
          ->Unit(benchmark::kMicrosecond);
  for (bool tensor_ops : {false, true})
    benchmark::RegisterBenchmark(
        (std::string("BetterSampleShare/") + (tensor_ops ? "tensor-ops" : "loop")).c_str(),
        BM_BetterSampleShare, tensor_ops)
        ->ArgName("batch")
        ->Arg(32)
        ->Arg(64)
        ->Unit(benchmark::kMicrosecond);
  for (const char* obs : {"pixels", "state"})
    for (const char* variant : {"C-DACN-G", "DACN-G"})
      for (bool all : {false, true})
        benchmark::RegisterBenchmark(
            (std::string("Act/") + obs + "/" + variant + "/" + (all ? "all-torsos" : "actor-path"))
                .c_str(),
            BM_Act, std::string(obs), std::string(variant), all)
            ->ArgName("threads")
            ->Arg(1)
            ->Arg(2)
            ->UseRealTime()
            ->Unit(benchmark::kMicrosecond);
  for (const char* obs : {"pixels", "state"})
    for (const char* variant : {"C-DACN-G", "DACN-G"})
      benchmark::RegisterBenchmark((std::string("LearnerIteration/") + obs + "/" + variant).c_str(),
                                   BM_LearnerIteration, std::string(obs), std::string(variant))
          ->ArgName("threads")
          ->Arg(1)
          ->Arg(2)
          ->UseRealTime()
          ->Unit(benchmark::kMillisecond);
  return true;
}();

}  // namespace
