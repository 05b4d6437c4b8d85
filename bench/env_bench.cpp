// Environment throughput, for every registered environment by name (docs/benchmarks.md):
//   EnvStep/<env>        step + observe(): what a state-observation agent pays per step
//   EnvStepPixels/<env>  step + render_gray() of the 84x84 frame: what a pixel agent pays
//   EnvRenderRgb/<env>   step + render_rgb(): the colour frame of videos (the step is
//                        negligible next to the render)
// items_per_second is steps per second on one core. Actions cycle through a fixed table of
// uniform random actions in [-1, 1] (so the RNG is not measured); a finished episode is
// reset inside the loop, as a training loop would. Environments whose factory throws are
// skipped with the error message.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/rng.hpp"
#include "env/registry.hpp"

namespace {

using cdacn::env::Env;

constexpr std::size_t kActionTable = 4096;  // a power of two: the index wraps with a mask

std::vector<double> action_table(int dim) {
  cdacn::Rng rng(12345);
  std::vector<double> a(kActionTable * static_cast<std::size_t>(dim));
  for (auto& x : a) x = rng.uniform(-1.0, 1.0);
  return a;
}

std::unique_ptr<Env> make_or_skip(benchmark::State& state, const std::string& name) {
  try {
    auto env = cdacn::env::make_env(name);
    env->reset(0);
    return env;
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return nullptr;
  }
}

// Runs `per_step(env)` after every step of the action table; counts steps as items.
template <class PerStep>
void run_steps(benchmark::State& state, const std::string& name, PerStep per_step) {
  const auto env = make_or_skip(state, name);
  if (!env) return;
  const auto dim = static_cast<std::size_t>(env->spec().action_dim);
  const std::vector<double> actions = action_table(env->spec().action_dim);
  std::size_t i = 0;
  for (auto _ : state) {
    const auto r = env->step({&actions[i * dim], dim});
    i = (i + 1) & (kActionTable - 1);
    per_step(*env);
    if (r.done()) env->reset();
  }
  state.SetItemsProcessed(state.iterations());
}

void BM_EnvStep(benchmark::State& state, const std::string& name) {
  std::vector<float> obs;
  run_steps(state, name, [&](const Env& env) {
    obs.resize(env.spec().observation.size());
    env.observe(obs);
    benchmark::DoNotOptimize(obs.data());
  });
}

void BM_EnvStepPixels(benchmark::State& state, const std::string& name) {
  std::vector<std::uint8_t> frame(cdacn::env::kPixelCount);
  run_steps(state, name, [&](const Env& env) {
    env.render_gray(frame);
    benchmark::DoNotOptimize(frame.data());
    benchmark::ClobberMemory();
  });
}

void BM_EnvRenderRgb(benchmark::State& state, const std::string& name) {
  run_steps(state, name, [&](const Env& env) {
    const auto img = env.render_rgb();
    benchmark::DoNotOptimize(img.data.data());
  });
}

const bool registered = [] {
  for (const auto& info : cdacn::env::registered_envs()) {
    benchmark::RegisterBenchmark(("EnvStep/" + info.name).c_str(), BM_EnvStep, info.name);
    benchmark::RegisterBenchmark(("EnvStepPixels/" + info.name).c_str(), BM_EnvStepPixels,
                                 info.name);
    benchmark::RegisterBenchmark(("EnvRenderRgb/" + info.name).c_str(), BM_EnvRenderRgb, info.name)
        ->Unit(benchmark::kMicrosecond);
  }
  return true;
}();

}  // namespace
