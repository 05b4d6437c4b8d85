// Environment micro-benchmarks (placeholder until the benchmark suite lands).
#include <benchmark/benchmark.h>

#include "env/pendulum.hpp"

static void BM_PendulumStep(benchmark::State& state) {
  auto env = cdacn::env::make_pendulum({});
  env->reset(0);
  const double a[1] = {0.5};
  for (auto _ : state) {
    if (env->step(a).done()) env->reset();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PendulumStep);
