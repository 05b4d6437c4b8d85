// dense.hpp's kernels over oneDNN's matmul (any x86-64 CPU; oneDNN picks its code for the CPU
// at run time and uses the OpenMP threads) and plain loops, which OpenMP splits where they are
// long (elementwise, so the split does not change a result).
#include <array>
#include <cmath>
#include <map>

#include <dnnl.hpp>

#include "nn/adam_element.hpp"
#include "nn/dense.hpp"
#include "nn/onednn.hpp"

namespace cdacn::nn::dense {

namespace {

using dims = dnnl::memory::dims;
using dnnl::memory;

// C [m x n] = A [m x k] B [k x n] (+ bias [n]), A and B read through strides, so a transposed
// operand or a block of columns needs no copy. One primitive per shape, made on first use.
struct Product {
  std::int64_t m, k, n;
  std::array<std::int64_t, 2> a_strides, b_strides;
  bool bias;
  auto key() const { return std::tuple(m, k, n, a_strides, b_strides, bias); }
};

void multiply(const Product& p, const float* a, const float* b, const float* bias, float* c) {
  using Key = decltype(p.key());
  struct Made {
    dnnl::matmul primitive;
    memory::desc a, b, bias, c;
  };
  thread_local std::map<Key, Made> made;
  auto it = made.find(p.key());
  if (it == made.end()) {
    const auto f32 = memory::data_type::f32;
    Made m;
    m.a = memory::desc({p.m, p.k}, f32, dims{p.a_strides[0], p.a_strides[1]});
    m.b = memory::desc({p.k, p.n}, f32, dims{p.b_strides[0], p.b_strides[1]});
    m.c = memory::desc({p.m, p.n}, f32, dims{p.n, 1});
    if (p.bias) m.bias = memory::desc({1, p.n}, f32, dims{p.n, 1});
    const dnnl::matmul::desc d(m.a, m.b, m.bias, m.c);
    m.primitive = dnnl::matmul(dnnl::matmul::primitive_desc(d, onednn::engine()));
    it = made.emplace(p.key(), std::move(m)).first;
  }
  const Made& m = it->second;
  const auto& e = onednn::engine();
  const auto mem = [&e](const memory::desc& d, const float* x) {
    return memory(d, e, const_cast<float*>(x));
  };
  std::unordered_map<int, memory> args{
      {DNNL_ARG_SRC, mem(m.a, a)}, {DNNL_ARG_WEIGHTS, mem(m.b, b)}, {DNNL_ARG_DST, mem(m.c, c)}};
  if (p.bias) args.emplace(DNNL_ARG_BIAS, mem(m.bias, bias));
  m.primitive.execute(onednn::stream(), args);
  onednn::stream().wait();
}

void forward(const float* x, std::int64_t rows, std::int64_t in, const float* w, const float* b,
             std::int64_t out, float* y) {
  // y = x w^T: w [out x in] read as [in x out] with strides (1, in).
  multiply({rows, in, out, {in, 1}, {1, in}, true}, x, w, b, y);
}

void backward_input(const float* dy, std::int64_t rows, std::int64_t out, const float* w,
                    std::int64_t in, float* dx) {
  multiply({rows, out, in, {out, 1}, {in, 1}, false}, dy, w, nullptr, dx);
}

void backward_weight(const float* dy, const float* x, std::int64_t rows, std::int64_t out,
                     std::int64_t in, float* dw, float* db) {
  // dw = dy^T x: dy [rows x out] read as [out x rows] with strides (1, out).
  multiply({out, rows, in, {1, out}, {in, 1}, false}, dy, x, nullptr, dw);
  for (std::int64_t j = 0; j < out; ++j) db[j] = 0;
  for (std::int64_t i = 0; i < rows; ++i)
    for (std::int64_t j = 0; j < out; ++j) db[j] += dy[i * out + j];
}

void backward_input_columns(const float* dy, std::int64_t rows, std::int64_t out, const float* w,
                            std::int64_t in, std::int64_t first, std::int64_t count, float* dx) {
  multiply({rows, out, count, {out, 1}, {in, 1}, false}, dy, w + first, nullptr, dx);
}

// Shorter loops stay on one thread. The `parallel :` modifier matters: a bare if clause on a
// combined `parallel for simd` applies to its simd part too (OpenMP 5.0), and a false one runs
// the scalar loop, so every loop below 32k elements (all of a state network's) went scalar,
// with a branch per element (docs/benchmarks.md, "The elementwise loops, vectorised").
constexpr std::int64_t kParallelFrom = 1 << 15;

// Multiplying by 1 is exact, so d * (z > 0 ? 1 : slope) is the select, without a branch.
void leaky_relu(const float* __restrict z, std::int64_t n, float slope, float* __restrict h) {
#pragma omp parallel for simd if (parallel : n >= kParallelFrom)
  for (std::int64_t i = 0; i < n; ++i) h[i] = z[i] * (z[i] > 0 ? 1.0f : slope);
}

void leaky_relu_backward(const float* __restrict z, std::int64_t n, float slope,
                         float* __restrict d) {
#pragma omp parallel for simd if (parallel : n >= kParallelFrom)
  for (std::int64_t i = 0; i < n; ++i) d[i] *= z[i] > 0 ? 1.0f : slope;
}

template <bool kDecay>
void adam_loop(float* __restrict p, const float* __restrict g, float* __restrict m,
               float* __restrict v, std::int64_t n, const AdamStep s) {
#pragma omp parallel for simd if (parallel : n >= kParallelFrom)
  for (std::int64_t i = 0; i < n; ++i) adam_element<kDecay>(p[i], g[i], m[i], v[i], s);
}

void adam(float* p, const float* g, float* m, float* v, std::int64_t n, const AdamStep& s) {
  // adam_element.hpp's expression, as dense_avx512.cpp's (no fused multiply-add: this file is
  // compiled for plain x86-64). The constants are passed by value, so they stay in registers.
  if (s.weight_decay != 0)
    adam_loop<true>(p, g, m, v, n, s);
  else
    adam_loop<false>(p, g, m, v, n, s);
}

}  // namespace

const Kernels& onednn() {
  static const Kernels k{"oneDNN",
                         &forward,
                         &backward_input,
                         &backward_weight,
                         &backward_input_columns,
                         &leaky_relu,
                         &leaky_relu_backward,
                         &adam};
  return k;
}

}  // namespace cdacn::nn::dense
