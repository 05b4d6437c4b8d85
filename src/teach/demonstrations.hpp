#pragma once
// Experience from a teacher (thesis section VII; docs/teachers.md): because the policy is
// deterministic and the critic learns off-policy, what a scripted controller or a person did can
// fill replay memory. A demonstration episode is stored as (seed, actions) only: the environments
// are deterministic, so replaying the actions from reset(seed) regenerates every observation, and
// one file serves state and pixel training alike while staying tiny.
//
// File format (docs/teachers.md): JSON lines. The first line is the header
//   {"format":"cdacn-demonstrations","version":1,"env":"bounce","env_config":{...},
//    "teacher":"scripted"}
// and every further line one episode
//   {"seed":0,"actions":[[0.5],[-1.0],...],"total_reward":14.5}
// Reals are written in the shortest form that reads back as the same double, so the actions
// replay bit-exactly.
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "env/env.hpp"

namespace cdacn::teach {

inline constexpr const char* kFormatName = "cdacn-demonstrations";
inline constexpr int kFormatVersion = 1;
// Who produced the actions.
inline const std::vector<std::string> kTeachers = {"scripted", "human"};

struct DemoEpisode {
  std::uint64_t seed = 0;
  std::vector<std::vector<double>> actions;  // one per step, each in [-1, 1]^N
  double total_reward = 0;                   // sum of the rewards of those steps
};

struct Demonstrations {
  std::string env;            // registry name
  nlohmann::json env_config;  // the resolved configuration, EnvSpec::config
  std::string teacher;        // one of kTeachers
  std::vector<DemoEpisode> episodes;
};

// Writes to `path`.tmp, then renames it into place, so a reader never sees half a file.
// Error if `path` exists and !force, or if `d` is invalid (no episodes, an episode without
// actions, actions of different lengths, a non-finite value, an action outside [-1, 1], an
// unknown teacher), or the file cannot be written.
void write_demonstrations(const Demonstrations& d, const std::string& path, bool force);

// Reads and validates a whole file. Error naming the file and the 1-based line for anything
// malformed: not JSON, wrong format or version, missing or unknown keys, wrong types, NaN or
// inf, actions outside [-1, 1], actions of a different length than the first one, an empty
// episode, no episodes. Blank lines are skipped; Windows line endings are accepted.
Demonstrations read_demonstrations(const std::string& path);

// Error if the demonstrations were recorded in another environment: a different env name, a
// different resolved configuration (the message names the settings that differ), or actions
// of another length than spec.action_dim.
void check_compatible(const Demonstrations& d, const env::EnvSpec& spec);

// Replays one episode: env.reset(ep.seed), then steps every action, calling on_step(result)
// after each step (the env then shows the step's outcome: observe it there). Error if the
// episode ends before the last action or the replayed return differs from total_reward by
// more than 1e-9 relative (the environments are deterministic, so a mismatch means another
// environment, another build of it, or a corrupted file).
void replay_episode(env::Env& env, const DemoEpisode& ep,
                    const std::function<void(const env::StepResult&)>& on_step);

// The same through whatever wraps the env and must see every reset and step (an
// env::FrameStack, a train::Observer): `reset(seed)` and `step(action)` must reset / step it.
// For example, with an Observer `obs`:
//   replay_episode([&](std::uint64_t s) { obs.reset(s); },
//                  [&](std::span<const double> a) { return obs.step(a); }, ep, on_step);
using ResetFn = std::function<void(std::uint64_t seed)>;
using StepFn = std::function<env::StepResult(std::span<const double> action)>;
void replay_episode(const ResetFn& reset, const StepFn& step, const DemoEpisode& ep,
                    const std::function<void(const env::StepResult&)>& on_step);

// Sum of total_reward and of the episodes' lengths (for summaries).
double total_return(const Demonstrations& d);
std::int64_t total_steps(const Demonstrations& d);

}  // namespace cdacn::teach
