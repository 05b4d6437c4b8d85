// Learner micro-benchmarks (docs/benchmarks.md), on the same synthetic iteration as
// `cdacn bench` (src/bench/bench.cpp): act at batch 1, sample 32 from a filled replay memory,
// one critic + actor update, the target copy every C.
//   LearnerIteration/<observation>/<variant>/threads:<n>
// items_per_second is learner iterations per second of wall time (UseRealTime: with two
// intra-op threads CPU time would count both cores).
#include <benchmark/benchmark.h>

#include <torch/torch.h>

#include "bench/bench.hpp"
#include "train/trainer.hpp"

namespace {

void BM_LearnerIteration(benchmark::State& state, const std::string& observation,
                         const std::string& variant) {
  auto c = cdacn::bench::variant_config("acrobot", observation, variant);
  c.threads = state.range(0);
  cdacn::train::configure_compute(c);
  cdacn::bench::SyntheticLearner learner(c);
  learner.run(5);  // warm-up
  for (auto _ : state) learner.run(1);
  state.SetItemsProcessed(state.iterations());
}

const bool registered = [] {
  for (const char* obs : {"pixels", "state"})
    for (const char* variant : {"C-DACN-G", "DACN-G"})
      benchmark::RegisterBenchmark(
          (std::string("LearnerIteration/") + obs + "/" + variant).c_str(), BM_LearnerIteration,
          std::string(obs), std::string(variant))
          ->ArgName("threads")
          ->Arg(1)
          ->Arg(2)
          ->UseRealTime()
          ->Unit(benchmark::kMillisecond);
  return true;
}();

}  // namespace
