#pragma once
// N environments stepped together, across threads, for the Python vector API (docs/python.md):
// batched observations, rewards and flags in contiguous buffers, and Gymnasium's autoreset
// (next-step, Gymnasium 1.x's default, same-step, or disabled). Each environment is a NativeEnv
// with its own RNG, so the results do not depend on the thread count.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "python/native_env.hpp"

namespace cdacn::python {

// A fixed set of threads that runs one function over [0, n) split into contiguous parts, the
// first part on the calling thread. Started once: a step costs a wake-up, not a thread start.
// Waiting threads spin briefly (about 50 us) before they sleep, since a vector step of small
// environments lasts microseconds and a condition-variable wake-up costs about as much.
class WorkerPool {
 public:
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  int threads() const { return static_cast<int>(workers_.size()) + 1; }
  // Calls part(begin, end) for each part; returns when all are done, rethrowing the first
  // exception any part threw.
  void run(std::size_t n, const std::function<void(std::size_t, std::size_t)>& part);

 private:
  void work(int index);
  std::pair<std::size_t, std::size_t> bounds(int index) const;
  // Written by run() before it increases generation_, read by the workers after they see it.
  alignas(64) std::atomic<std::uint64_t> generation_ = 0;
  const std::function<void(std::size_t, std::size_t)>* part_ = nullptr;
  std::size_t n_ = 0;
  // Parts still running; the last worker to finish wakes run() if it went to sleep.
  alignas(64) std::atomic<int> pending_ = 0;
  std::atomic<bool> caller_sleeping_ = false;
  std::atomic<int> sleeping_workers_ = 0;
  std::atomic<bool> stopping_ = false;
  alignas(64) std::mutex mutex_;
  std::condition_variable wake_, done_;
  std::vector<std::exception_ptr> errors_;  // one per worker, read once pending_ is 0
  std::vector<std::thread> workers_;
};

enum class Autoreset {
  NextStep,  // the step after an episode's end resets that env: reward 0, both flags false
  SameStep,  // the ending step resets at once; its last observation goes to final_obs
  Disabled,  // no autoreset: the caller resets ended envs (reset with a mask) before a step
};

class VectorEnv {
 public:
  // Error for num_envs outside [1, 4096], threads outside [1, 256], or any error a single
  // environment would give.
  VectorEnv(const std::string& name, int num_envs, bool pixels, int frames,
            const Overrides& settings, int threads, Autoreset autoreset);

  int size() const { return static_cast<int>(envs_.size()); }
  int threads() const { return pool_.threads(); }
  Autoreset autoreset() const { return autoreset_; }
  const NativeEnv& env(int i) const { return *envs_[static_cast<std::size_t>(i)]; }
  bool pixels() const { return envs_.front()->pixels(); }
  std::size_t observation_size() const { return envs_.front()->observation_size(); }
  int action_dim() const { return envs_.front()->spec().action_dim; }

  // Resets the environments of `mask` (empty: all; else one flag per environment, at least
  // one set; the others keep their episodes and observations): seeds empty (each continues
  // its stream; entropy at the first reset) or one entry per environment (nullopt: that one
  // continues; entries outside the mask are unused).
  void reset(const std::vector<std::optional<std::uint64_t>>& seeds,
             const std::vector<std::uint8_t>& mask = {});
  // actions: size() * action_dim() values, row-major. Every action is checked (finite) before
  // any environment moves, so a bad batch changes nothing: Error naming the environment.
  // Disabled autoreset: CallOrderError naming the first environment whose episode ended and
  // was not reset, before any environment moves.
  void step(std::span<const double> actions);

  // The buffers the last reset or step wrote (observations: size() * observation_size()).
  std::span<const float> state_observations() const { return state_obs_; }
  std::span<const std::uint8_t> pixel_observations() const { return pixel_obs_; }
  std::span<const double> rewards() const { return rewards_; }
  std::span<const std::uint8_t> terminated() const { return terminated_; }
  std::span<const std::uint8_t> truncated() const { return truncated_; }
  // Same-step autoreset: which environments ended in the last step, and their last
  // observations (rows of the ended environments only are meaningful).
  std::span<const std::uint8_t> ended() const { return ended_; }
  std::span<const float> final_state_observations() const { return final_state_; }
  std::span<const std::uint8_t> final_pixel_observations() const { return final_pixels_; }

  // Every environment's NativeEnv::set_time_limit (0: none).
  void set_time_limit(std::int64_t steps);
  void close();

  // Held for the whole of each call from Python (reset, step, render, close): the buffers and
  // the worker pool serve one call at a time, and a step releases the GIL, so two Python
  // threads could otherwise enter at once (the pool is not reentrant: they hung).
  std::mutex& calls() { return calls_; }

 private:
  void observe_into(std::size_t i, bool final_row);
  void step_one(std::size_t i, std::span<const double> action);
  std::vector<std::unique_ptr<NativeEnv>> envs_;
  Autoreset autoreset_;
  WorkerPool pool_;
  bool started_ = false;
  std::vector<std::uint8_t> needs_reset_;  // ended in the previous step (not reset since)
  std::vector<float> state_obs_, final_state_;
  std::vector<std::uint8_t> pixel_obs_, final_pixels_;
  std::vector<double> rewards_;
  std::vector<std::uint8_t> terminated_, truncated_, ended_;
  std::mutex calls_;
};

}  // namespace cdacn::python
