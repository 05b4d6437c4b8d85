#include "python/vector_env.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/error.hpp"

namespace cdacn::python {

WorkerPool::WorkerPool(int threads) {
  if (threads < 1 || threads > 256)
    throw Error("threads must be in [1, 256] (got " + std::to_string(threads) + ")");
  errors_.resize(static_cast<std::size_t>(threads));
  for (int i = 1; i < threads; ++i) workers_.emplace_back([this, i] { work(i); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  for (auto& t : workers_) t.join();
}

namespace {
// Spins (with the CPU's pause hint) until done() or 50 us have passed; true if done.
template <class Done>
bool spin_until(Done done) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(50);
  for (;;) {
    for (int i = 0; i < 64; ++i) {
      if (done()) return true;
#if defined(__x86_64__) || defined(__i386__)
      __builtin_ia32_pause();
#endif
    }
    if (std::chrono::steady_clock::now() > until) return done();
  }
}
}  // namespace

std::pair<std::size_t, std::size_t> WorkerPool::bounds(int index) const {
  const auto t = static_cast<std::size_t>(threads());
  const auto i = static_cast<std::size_t>(index);
  return {n_ * i / t, n_ * (i + 1) / t};
}

// The hand-offs are sequentially consistent atomics: a side that goes to sleep first announces
// it (sleeping_workers_, caller_sleeping_) and then checks the condition again, and the other
// side changes the condition first and then looks at the announcement, so no wake-up is lost;
// the mutex is taken only on the sleeping path.
void WorkerPool::work(int index) {
  std::uint64_t seen = 0;
  for (;;) {
    const auto started = [&] { return stopping_.load() || generation_.load() != seen; };
    if (!spin_until(started)) {
      std::unique_lock lock(mutex_);
      ++sleeping_workers_;
      wake_.wait(lock, started);
      --sleeping_workers_;
    }
    if (stopping_) return;
    seen = generation_.load();
    const auto [begin, end] = bounds(index);
    auto& error = errors_[static_cast<std::size_t>(index)];
    error = nullptr;
    try {
      if (begin < end) (*part_)(begin, end);
    } catch (...) {
      error = std::current_exception();
    }
    if (pending_.fetch_sub(1) == 1 && caller_sleeping_.load()) {
      std::lock_guard lock(mutex_);
      done_.notify_one();
    }
  }
}

void WorkerPool::run(std::size_t n, const std::function<void(std::size_t, std::size_t)>& part) {
  if (workers_.empty()) {
    if (n > 0) part(0, n);
    return;
  }
  part_ = &part;
  n_ = n;
  pending_ = static_cast<int>(workers_.size());
  ++generation_;
  if (sleeping_workers_.load() > 0) {
    std::lock_guard lock(mutex_);
    wake_.notify_all();
  }
  std::exception_ptr mine;
  try {
    const auto [begin, end] = bounds(0);
    if (begin < end) part(begin, end);
  } catch (...) {
    mine = std::current_exception();
  }
  const auto finished = [&] { return pending_.load() == 0; };
  if (!spin_until(finished)) {
    std::unique_lock lock(mutex_);
    caller_sleeping_ = true;
    done_.wait(lock, finished);
    caller_sleeping_ = false;
  }
  if (mine) std::rethrow_exception(mine);
  for (std::size_t i = 1; i < errors_.size(); ++i)
    if (errors_[i]) std::rethrow_exception(errors_[i]);
}

namespace {
int checked_count(int num_envs) {
  if (num_envs < 1 || num_envs > 4096)
    throw Error("num_envs must be in [1, 4096] (got " + std::to_string(num_envs) + ")");
  return num_envs;
}
}  // namespace

VectorEnv::VectorEnv(const std::string& name, int num_envs, bool pixels, int frames,
                     const Overrides& settings, int threads, Autoreset autoreset)
    : autoreset_(autoreset), pool_(threads) {
  const auto n = static_cast<std::size_t>(checked_count(num_envs));
  for (std::size_t i = 0; i < n; ++i)
    envs_.push_back(std::make_unique<NativeEnv>(name, pixels, frames, settings));
  const std::size_t obs = n * observation_size();
  if (pixels) {
    pixel_obs_.resize(obs);
    if (autoreset == Autoreset::SameStep) final_pixels_.resize(obs);
  } else {
    state_obs_.resize(obs);
    if (autoreset == Autoreset::SameStep) final_state_.resize(obs);
  }
  needs_reset_.assign(n, 0);
  rewards_.assign(n, 0.0);
  terminated_.assign(n, 0);
  truncated_.assign(n, 0);
  ended_.assign(n, 0);
}

void VectorEnv::observe_into(std::size_t i, bool final_row) {
  const std::size_t k = observation_size();
  if (pixels()) {
    auto& buf = final_row ? final_pixels_ : pixel_obs_;
    envs_[i]->observe(std::span<std::uint8_t>(buf.data() + i * k, k));
  } else {
    auto& buf = final_row ? final_state_ : state_obs_;
    envs_[i]->observe(std::span<float>(buf.data() + i * k, k));
  }
}

void VectorEnv::reset(const std::vector<std::optional<std::uint64_t>>& seeds,
                      const std::vector<std::uint8_t>& mask) {
  if (envs_.front()->closed()) throw CallOrderError("reset() after close()");
  if (!seeds.empty() && seeds.size() != envs_.size())
    throw Error("reset(seed=...) needs one seed per environment: got " +
                std::to_string(seeds.size()) + " for " + std::to_string(envs_.size()));
  if (!mask.empty()) {
    if (mask.size() != envs_.size())
      throw Error("reset_mask holds " + std::to_string(mask.size()) + " flags for " +
                  std::to_string(envs_.size()) + " environments");
    if (std::find(mask.begin(), mask.end(), 1) == mask.end())
      throw Error("reset_mask must select at least one environment");
    if (!started_) throw CallOrderError("reset(options={'reset_mask': ...}) before reset()");
  }
  const auto chosen = [&](std::size_t i) { return mask.empty() || mask[i]; };
  pool_.run(envs_.size(), [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      if (!chosen(i)) continue;
      envs_[i]->reset(seeds.empty() ? std::nullopt : seeds[i]);
      observe_into(i, false);
    }
  });
  for (std::size_t i = 0; i < envs_.size(); ++i) {
    if (!chosen(i)) continue;
    needs_reset_[i] = terminated_[i] = truncated_[i] = ended_[i] = 0;
    rewards_[i] = 0.0;
  }
  started_ = true;
}

void VectorEnv::step_one(std::size_t i, std::span<const double> action) {
  NativeEnv& e = *envs_[i];
  ended_[i] = 0;
  if (autoreset_ == Autoreset::NextStep && needs_reset_[i]) {
    e.reset(std::nullopt);
    needs_reset_[i] = 0;
    rewards_[i] = 0;
    terminated_[i] = truncated_[i] = 0;
    observe_into(i, false);
    return;
  }
  const env::StepResult r = e.step(action);
  rewards_[i] = r.reward;
  terminated_[i] = r.terminated;
  truncated_[i] = r.truncated;
  if (r.done() && autoreset_ == Autoreset::SameStep) {
    observe_into(i, true);
    ended_[i] = 1;
    e.reset(std::nullopt);
  }
  needs_reset_[i] = r.done();
  observe_into(i, false);
}

void VectorEnv::step(std::span<const double> actions) {
  if (envs_.front()->closed()) throw CallOrderError("step() after close()");
  if (!started_) throw CallOrderError("step() before reset()");
  const auto dim = static_cast<std::size_t>(action_dim());
  if (actions.size() != envs_.size() * dim)
    throw Error("actions hold " + std::to_string(actions.size()) + " values, expected " +
                std::to_string(envs_.size()) + " x " + std::to_string(dim));
  for (std::size_t i = 0; i < actions.size(); ++i)
    if (!std::isfinite(actions[i]))
      throw Error("the action of environment " + std::to_string(i / dim) + " is not finite (" +
                  std::to_string(actions[i]) + "); no environment stepped");
  if (autoreset_ == Autoreset::Disabled)
    for (std::size_t i = 0; i < envs_.size(); ++i)
      if (needs_reset_[i])
        throw CallOrderError("step(): the episode of environment " + std::to_string(i) +
                             " ended and autoreset is disabled: reset it first (reset(options="
                             "{'reset_mask': mask})); no environment stepped");
  pool_.run(envs_.size(), [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) step_one(i, actions.subspan(i * dim, dim));
  });
}

void VectorEnv::set_time_limit(std::int64_t steps) {
  for (auto& e : envs_) e->set_time_limit(steps);
}

void VectorEnv::close() {
  for (auto& e : envs_) e->close();
}

}  // namespace cdacn::python
