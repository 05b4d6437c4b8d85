#pragma once
// Training: Algorithm 2 (thesis section VII) with the thesis's evaluation protocol (section
// VIII): act (epsilon-random or pi), execute and store, sample, update the actor and the
// critic, copy the targets every C iterations; at iteration 0 and every eval_every iterations
// evaluate the greedy policy on an environment of its own (train/evaluation.hpp). The loop is
// Run::algorithm2 in trainer.cpp; its parts: train/experience.hpp (replay and demonstrations),
// agent/learner.hpp (steps 4-8), train/run_log.hpp (the logs), train/loop_state.hpp and
// train/checkpoint.hpp (stop and resume). docs/design.md maps the thesis onto these files.
#include <cstdint>
#include <functional>
#include <span>
#include <string>

#include "agent/learner.hpp"
#include "core/run_lock.hpp"
#include "train/evaluation.hpp"
#include "train/observer.hpp"
#include "train/run_log.hpp"
#include "train/train_config.hpp"

namespace cdacn::train {

struct TrainHooks {
  // Called once the run directory is claimed and every input checked, before any training,
  // with the iteration it starts from: 0 for a new run (or a resumed one with no checkpoint),
  // the checkpoint's for a resume (its stopped evaluation, if any, runs first).
  std::function<void(std::int64_t from_iteration)> on_start;
  std::function<void(const MetricsRow&)> on_eval;
  // Called every few hundred iterations with (iteration, seconds since start).
  std::function<void(std::int64_t, double, double epsilon, const MetricsRow* last)> on_progress;
  // Asked after every iteration (with the number done); true: write a checkpoint and return
  // (a signal handler's flag, or a test stopping a run on purpose).
  std::function<bool(std::int64_t)> stop_requested;
  // Asked during an evaluation, every kInterruptCheckSteps greedy steps (a signal handler's
  // flag: set it with stop_requested). True stops the run there: the checkpoint is of the
  // iteration whose evaluation it cut short, and the resume runs that evaluation first, so the
  // logs are as if it had never stopped. A stop during the untrained policy's evaluation keeps
  // nothing (the resume starts the run again).
  std::function<bool()> interrupt_requested;
  // Probes for tests (unset in normal runs). on_step: after step 2 of iteration `iteration`
  // (0-based), the executed action and the environment's answer. on_iteration: after the
  // update and the target copy of the iteration that made `done` iterations, with the
  // minibatch the learner was updated with (nullptr before the warm-up).
  std::function<void(std::int64_t iteration, std::span<const double> action,
                     const env::StepResult& result)>
      on_step;
  std::function<void(std::int64_t done, agent::Learner& learner, const agent::TrainBatch* batch)>
      on_iteration;
};

struct TrainOutcome {
  bool finished = false;          // all iterations ran; model.pt written
  std::int64_t iterations = 0;    // iterations done
  bool already_finished = false;  // resume() found model.pt and did nothing
};

// Trains per `config`, writing into `out_dir` (must not exist or be empty: Error otherwise;
// locked for the run, core/run_lock.hpp):
// config.toml (resolved), metrics.csv (one row per evaluation; deterministic given the config),
// timing.csv (wall-clock seconds at each evaluation), episodes.csv (one row per training
// episode) and model.pt (the online networks) with model.pt.sha256 at the end.
// A checkpoint (checkpoint.hpp) is written every run.checkpoint_every iterations and when
// stop_requested says so; it is removed when the run finishes.
TrainOutcome train(const TrainConfig& config, const std::string& out_dir,
                   const TrainHooks& hooks = {});

// What every entry point does before any tensor work: glibc keeps freed memory for reuse
// (core/allocator.hpp) and torch gets the run's intra-op thread count (run.threads, at most
// one per core: TrainConfig::threads_used).
void configure_compute(const TrainConfig& config);

// Continues the run in `run_dir` from its latest checkpoint (or from the start if it has none)
// with its own config.toml. The finished run's metrics.csv and episodes.csv are byte for byte
// those of a run straight through. Error for a missing or non-run directory or a corrupt or
// mismatched checkpoint, or a directory another process is writing (its lock is held),
// before any file is changed.
TrainOutcome resume(const std::string& run_dir, const TrainHooks& hooks = {});

// Loads a finished run's config.toml and model.pt into a learner (for `cdacn eval`), after
// checking model.pt against model.pt.sha256.
struct LoadedRun {
  TrainConfig config;
  std::unique_ptr<agent::Learner> learner;
};
LoadedRun load_run(const std::string& run_dir);

// Creates `dir` (and parents) and takes its lock; Error if it holds anything but the lock
// file, so no earlier result is ever overwritten, or if another process holds the lock.
RunLock claim_output_dir(const std::string& dir);

}  // namespace cdacn::train
