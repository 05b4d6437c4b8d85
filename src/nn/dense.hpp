#pragma once
// Dense-layer arithmetic on row-major float arrays, for the fused learner
// (agent/fused_learner.hpp; docs/design.md, "The fused learner"), in two implementations of one
// table of kernels:
//   avx512(): Eigen's AVX-512 kernels, single-threaded (dense_avx512.cpp, compiled for AVX-512:
//             callable only where avx512_available()); the state networks' kernels there.
//   onednn(): oneDNN's matmul, which picks its own code for the CPU it runs on and uses the
//             OpenMP threads LibTorch sets (run.threads), and plain loops (dense_onednn.cpp);
//             every x86-64 CPU; the pixel networks' kernels everywhere.
// The two sum in different orders, so they agree to rounding, not bit for bit; each is
// deterministic for a given thread count.
//
// Shapes follow torch::nn::Linear: a layer's weight w is [out x in] row-major, its bias b is
// [out]; a batch of activations x is [rows x in] row-major.
#include <cstdint>

namespace cdacn::nn::dense {

// One Adam step of n parameters, as torch::optim::Adam (LibTorch 1.13) computes it:
//   g' = g + weight_decay p;  m = beta1 m + (1 - beta1) g';  v = beta2 v + (1 - beta2) g'^2;
//   p += -step_size (m / (sqrt(v) / sqrt_bias_correction2 + eps)),
// with step_size = lr / (1 - beta1^t) and sqrt_bias_correction2 = sqrt(1 - beta2^t).
struct AdamStep {
  float beta1, beta2, one_minus_beta1, one_minus_beta2;  // 1 - beta rounded from double
  float eps, weight_decay, step_size, sqrt_bias_correction2;
};

struct Kernels {
  const char* name;
  // y = x w^T + b: [rows x out].
  void (*forward)(const float* x, std::int64_t rows, std::int64_t in, const float* w,
                  const float* b, std::int64_t out, float* y);
  // dx = dy w: [rows x in], the gradient with respect to the layer's input.
  void (*backward_input)(const float* dy, std::int64_t rows, std::int64_t out, const float* w,
                         std::int64_t in, float* dx);
  // dw = dy^T x: [out x in], and db = the column sums of dy: [out].
  void (*backward_weight)(const float* dy, const float* x, std::int64_t rows, std::int64_t out,
                          std::int64_t in, float* dw, float* db);
  // dx = dy w[:, first:first + count]: the gradient with respect to `count` of the input's
  // columns only (the critic's dQ/da needs the action columns of its first layer).
  void (*backward_input_columns)(const float* dy, std::int64_t rows, std::int64_t out,
                                 const float* w, std::int64_t in, std::int64_t first,
                                 std::int64_t count, float* dx);
  // h = leaky_relu(z) = z > 0 ? z : slope z, elementwise over n values.
  void (*leaky_relu)(const float* z, std::int64_t n, float slope, float* h);
  // d *= leaky_relu'(z), as ATen's backward takes it: 1 where z > 0, else the slope.
  void (*leaky_relu_backward)(const float* z, std::int64_t n, float slope, float* d);
  // AdamStep's update of p, m and v from g.
  void (*adam)(float* p, const float* g, float* m, float* v, std::int64_t n, const AdamStep& s);
};

// Whether this CPU runs dense_avx512.cpp's instructions (AVX-512 F, DQ, VL and BW).
bool avx512_available();
const Kernels& avx512();
const Kernels& onednn();

}  // namespace cdacn::nn::dense
