#pragma once
// Recording a teacher: a scripted controller (cdacn record) or a person at the keyboard
// (cdacn play), one episode at a time, into the demonstrations of demonstrations.hpp.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "env/env.hpp"
#include "env/registry.hpp"
#include "teach/demonstrations.hpp"

namespace cdacn::teach {

// An empty set of demonstrations for `env` (its name and resolved configuration).
Demonstrations demonstrations_for(const env::Env& env, const std::string& teacher);

// Records episodes as they are played: begin(seed), then one record() per step; an episode
// is finished when its step ended it (terminated or truncated) or max_steps steps ran.
class EpisodeRecorder {
 public:
  EpisodeRecorder(env::Env& env, std::int64_t max_steps);

  // env.reset(seed) and a new, empty current episode.
  void begin(std::uint64_t seed);
  // Steps the env with `action` (clipped to [-1, 1] first, so the file holds what the env
  // used) and records it. Error if no episode is running.
  env::StepResult step(std::span<const double> action);

  bool running() const { return running_; }
  // The current episode so far (also after it finished, until the next begin()).
  const DemoEpisode& current() const { return current_; }
  // The last step's result: done() if the env ended the episode (not max_steps).
  const env::StepResult& last() const { return last_; }
  std::int64_t max_steps() const { return max_steps_; }

 private:
  env::Env& env_;
  std::int64_t max_steps_;
  DemoEpisode current_;
  bool running_ = false;
  env::StepResult last_;
};

// One episode of `controller` from reset(seed), at most max_steps steps. `last` (if given)
// gets the last step's result (done() if the env ended the episode rather than max_steps).
DemoEpisode run_controller_episode(env::Env& env, const env::Controller& controller,
                                   std::uint64_t seed, std::int64_t max_steps,
                                   env::StepResult* last = nullptr);

}  // namespace cdacn::teach
