#pragma once
// Signals blocked in OpenMP's threads: the pool (libgomp's, shared by LibTorch, oneDNN and
// nn/dense_onednn.cpp) is made once per process and keeps its threads, each with the signal
// mask of the thread that made it. A pool made by an earlier parallel region with SIGINT and
// SIGTERM unblocked (in Python: any torch operation before cdacn.train) would take a Ctrl-C
// inside oneDNN's JIT gemm, which corrupts the heap (its kernels point rsp into the heap:
// docs/training.md, "When a run crashes"); blocking them in the calling thread alone does not
// reach those threads.
#include <signal.h>

namespace cdacn::nn {

// SIGINT and SIGTERM: the signals that ask a run to write a checkpoint and stop
// (docs/training.md), held blocked while its networks compute (cdacn train, cdacn.train).
inline sigset_t stop_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  return set;
}

// Adds `signals` to the blocked set of the calling thread and of every thread of OpenMP's pool
// (a parallel region as wide as the pool may be: max(omp_get_max_threads(), the CPUs)). Threads
// the pool makes later inherit the mask of the thread that makes them. Not undone: the pool's
// threads run no Python, so a process-directed signal then goes to a thread that does.
void block_in_openmp_threads(const sigset_t& signals);

}  // namespace cdacn::nn
