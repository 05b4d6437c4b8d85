// The fused learner's dense kernels alone (src/nn/dense.hpp; docs/benchmarks.md), each set this
// CPU runs: DenseAdam/<set>/n:<n> is one Adam step of n parameters (a state C-DACN-G on acrobot
// has ~6.8e4: torso 6 x 256, heads 256 x 128 x 1 and 257 x 128 x 1), DenseLeakyRelu/<set>/n:<n>
// one activation of n values. The AVX-512 set is single-threaded; oneDNN's set splits its loops
// over OpenMP's threads past 32k elements.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "nn/dense.hpp"

namespace {

namespace dense = cdacn::nn::dense;

const dense::Kernels& kernels(const std::string& set) {
  return set == "avx512" ? dense::avx512() : dense::onednn();
}

void BM_DenseAdam(benchmark::State& state, const std::string& set) {
  const auto n = state.range(0);
  std::vector<float> p(n), g(n), m(n), v(n);
  for (std::int64_t i = 0; i < n; ++i) {
    p[i] = std::cos(0.3f * static_cast<float>(i));
    g[i] = 1e-3f * std::sin(1.7f * static_cast<float>(i));
    v[i] = 1e-6f;
  }
  const dense::AdamStep s{0.9f, 0.999f, 0.1f, 0.001f, 1e-8f, 0.0f, 1e-4f, std::sqrt(0.002f)};
  for (auto _ : state) {
    kernels(set).adam(p.data(), g.data(), m.data(), v.data(), n, s);
    benchmark::DoNotOptimize(p.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}

void BM_DenseLeakyRelu(benchmark::State& state, const std::string& set) {
  const auto n = state.range(0);
  std::vector<float> z(n), h(n);
  for (std::int64_t i = 0; i < n; ++i) z[i] = std::sin(0.37f * static_cast<float>(i));
  for (auto _ : state) {
    kernels(set).leaky_relu(z.data(), n, 0.01f, h.data());
    benchmark::DoNotOptimize(h.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * n);
}

const bool registered = [] {
  for (const char* set : {"avx512", "onednn"}) {
    if (std::string(set) == "avx512" && !dense::avx512_available()) continue;
    benchmark::RegisterBenchmark((std::string("DenseAdam/") + set).c_str(), BM_DenseAdam,
                                 std::string(set))
        ->ArgName("n")
        ->Arg(4096)
        ->Arg(120'000)
        ->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((std::string("DenseLeakyRelu/") + set).c_str(), BM_DenseLeakyRelu,
                                 std::string(set))
        ->ArgName("n")
        ->Arg(32 * 400)
        ->Unit(benchmark::kMicrosecond);
  }
  return true;
}();

}  // namespace
