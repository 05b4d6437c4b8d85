// nn::block_in_openmp_threads: the stop signals reach the OpenMP pool's threads that were made
// with them unblocked (src/nn/openmp_signals.hpp). The pool is made here by OpenMP regions of
// this file (compiled with -fopenmp, no LibTorch header: CMakeLists.txt) after
// omp_set_num_threads, which is what LibTorch's set_num_threads does before its own regions.
#include <pthread.h>
#include <signal.h>

#include <array>

#include <gtest/gtest.h>
#include <omp.h>

#include "nn/openmp_signals.hpp"

namespace cdacn::nn {
namespace {

struct PoolThread {
  pthread_t id{};
  bool stops_blocked = false;
};

// Each thread of a parallel region (2 threads, as omp_set_num_threads(2) sets): which thread it
// is, and whether it blocks SIGINT and SIGTERM.
std::array<PoolThread, 2> pool_threads() {
  std::array<PoolThread, 2> seen;
#pragma omp parallel
  {
    sigset_t now;
    pthread_sigmask(SIG_BLOCK, nullptr, &now);
    seen.at(omp_get_thread_num()) = {
        pthread_self(), sigismember(&now, SIGINT) == 1 && sigismember(&now, SIGTERM) == 1};
  }
  return seen;
}

TEST(OpenMpSignals, BlocksTheStopSignalsInPoolThreadsMadeWithThemUnblocked) {
  const sigset_t stops = stop_signals();
  sigset_t before;
  pthread_sigmask(SIG_UNBLOCK, &stops, &before);
  omp_set_num_threads(2);
  const std::array<PoolThread, 2> made = pool_threads();
  ASSERT_FALSE(pthread_equal(made[0].id, made[1].id)) << "the region ran on one thread";
  ASSERT_FALSE(made[0].stops_blocked || made[1].stops_blocked);  // the case the function is for

  block_in_openmp_threads(stops);

  const std::array<PoolThread, 2> after = pool_threads();
  for (int i = 0; i < 2; ++i) {
    EXPECT_TRUE(pthread_equal(after[i].id, made[i].id)) << "thread " << i << " is a new one";
    EXPECT_TRUE(after[i].stops_blocked) << "thread " << i;
  }
  pthread_sigmask(SIG_SETMASK, &before, nullptr);
}

TEST(OpenMpSignals, ThreadsThePoolMakesLaterInheritTheBlock) {
  const sigset_t stops = stop_signals();
  sigset_t before;
  pthread_sigmask(SIG_UNBLOCK, &stops, &before);
  omp_set_num_threads(1);  // no pool thread yet
  block_in_openmp_threads(stops);
  omp_set_num_threads(2);
  for (const PoolThread& t : pool_threads()) EXPECT_TRUE(t.stops_blocked);
  pthread_sigmask(SIG_SETMASK, &before, nullptr);
}

TEST(OpenMpSignals, LeavesOtherSignalsAsTheyWere) {
  const sigset_t stops = stop_signals();
  sigset_t usr1;
  sigemptyset(&usr1);
  sigaddset(&usr1, SIGUSR1);
  sigset_t before;
  pthread_sigmask(SIG_UNBLOCK, &stops, &before);
  pthread_sigmask(SIG_UNBLOCK, &usr1, nullptr);
  block_in_openmp_threads(stops);
  sigset_t now;
  pthread_sigmask(SIG_BLOCK, nullptr, &now);
  EXPECT_EQ(sigismember(&now, SIGUSR1), 0);
  EXPECT_EQ(sigismember(&now, SIGINT), 1);  // the calling thread too
  pthread_sigmask(SIG_SETMASK, &before, nullptr);
}

}  // namespace
}  // namespace cdacn::nn
