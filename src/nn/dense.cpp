// Compiled without the AVX-512 flags of dense_avx512.cpp: this is what decides whether it may run.
#include "nn/dense.hpp"

namespace cdacn::nn::dense {

bool avx512_available() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw");
}

}  // namespace cdacn::nn::dense
