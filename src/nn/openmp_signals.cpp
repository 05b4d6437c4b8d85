// Compiled with -fopenmp (CMakeLists.txt); no LibTorch header in here.
#include "nn/openmp_signals.hpp"

#include <pthread.h>

#include <algorithm>

#include <omp.h>

namespace cdacn::nn {

void block_in_openmp_threads(const sigset_t& signals) {
  // Every thread of a team runs the region's body, and libgomp forms a team of n from its pool's
  // first n - 1 threads and the caller, so a team as wide as the pool reaches each of them.
  const int width = std::max(omp_get_max_threads(), omp_get_num_procs());
#pragma omp parallel num_threads(width)
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
}

}  // namespace cdacn::nn
