#pragma once
// One parameter's Adam step (dense.hpp's AdamStep formula), written once for both kernel sets:
// dense_onednn.cpp and dense_avx512.cpp each put it in their own loop, compiled with their own
// flags, and must give the same bits (tests/agent/fused_learner_test.cpp). The operations and
// their order are LibTorch 1.13's. Internal linkage on purpose: each including file keeps its
// own copy, so the linker can never hand the AVX-512 file's copy to code running on a CPU
// without AVX-512 (an inline function with external linkage would be merged into one).
#include "nn/dense.hpp"

namespace cdacn::nn::dense {
namespace {

// __builtin_sqrtf, not std::sqrt: correctly rounded either way, but this keeps <cmath>'s
// templates out of the AVX-512 file. With -fno-math-errno GCC vectorises it as vsqrtps.
template <bool kDecay>
inline void adam_element(float& p, float g, float& m, float& v, const AdamStep& s) {
  const float grad = kDecay ? g + s.weight_decay * p : g;
  m = s.beta1 * m + s.one_minus_beta1 * grad;
  v = s.beta2 * v + s.one_minus_beta2 * grad * grad;
  p += (-s.step_size) * (m / (__builtin_sqrtf(v) / s.sqrt_bias_correction2 + s.eps));
}

}  // namespace
}  // namespace cdacn::nn::dense
