#pragma once
// A grid of training runs (docs/training.md, "Grids"): by default the thesis's 16 (acrobot and
// bounce x consolidated and separate x S, TD, G, H, from pixels) at K seeds, optionally with the
// DDPG and TD3 baselines beside them. Each run has its own directory
//   GRID/<env>-<observation>/<variant>/seed<k>/
// which is what `cdacn report` reads. Planning is separate from running (grid/backend.hpp), so
// the plan and its checks are testable without starting a process.
#include <cstdint>
#include <string>
#include <vector>

#include "agent/actor_rule.hpp"
#include "core/names.hpp"
#include "train/train_config.hpp"

namespace cdacn::grid {

// The grid's architectures: "consolidated" (one shared torso, C-DACN) is true, "separate"
// (DACN) false.
const Names<bool>& architecture_names();

// The defaults are the thesis's grid: every actor rule and both architectures (from their name
// tables), from pixels.
struct GridSpec {
  std::vector<std::string> envs{"acrobot", "bounce"};
  train::Observation observation = train::Observation::Pixels;  // the thesis learns from pixels
  std::vector<agent::ActorRule> rules = agent::actor_rule_names().values();
  std::vector<bool> consolidated = architecture_names().values();
  std::vector<std::string> baselines;  // "ddpg", "td3"
  std::vector<std::int64_t> seeds{0};
  Overrides overrides;  // dotted --set applied to every run
};

enum class RunStatus { New, Interrupted, Finished };
std::string to_string(RunStatus s);

struct GridRun {
  std::string group, variant;  // "acrobot-pixels", "C-DACN-G"
  std::int64_t seed = 0;
  std::string dir;  // GRID/group/variant/seed<k>
  train::TrainConfig config;
  RunStatus status = RunStatus::New;
};

// The starting config of an environment and observation kind: the preset "<env>-<obs>" if
// there is one, otherwise "<env>-state" switched to `observation`; Error if neither exists.
train::TrainConfig base_config(const std::string& env, train::Observation observation);
// The same with the observation by name (Error for an unknown one).
train::TrainConfig base_config(const std::string& env, const std::string& observation);

// Every run of the grid under `root`, with its status read from disk: Finished (model.pt),
// Interrupted (config.toml but no model.pt), New. Error for an empty dimension, a duplicate,
// an unknown name or value, or an existing run whose config.toml differs from the one the grid
// would write now (the grid never overwrites or mixes results).
std::vector<GridRun> plan_grid(const GridSpec& spec, const std::string& root);

}  // namespace cdacn::grid
