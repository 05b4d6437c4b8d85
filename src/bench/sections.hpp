#pragma once
// The sections of `cdacn bench` (docs/benchmarks.md), one named function each, in the order
// they run: each measures with bench.hpp, reports its rows as it goes and adds its figures to
// the JSON. The command (cli/bench.cpp) picks them by name (--only) and prints the rows.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "train/train_config.hpp"

namespace cdacn::bench {

// Transitions in the learner section's synthetic replay memory.
inline constexpr std::int64_t kLearnerMemory = 5'000;

// What the sections measure: the run's config (validated) and the command's counts.
struct SectionInput {
  train::TrainConfig config;
  std::int64_t obs_dim = 0, action_dim = 0;
  std::int64_t iterations = 0;        // learner iterations per repeat
  std::int64_t train_iterations = 0;  // training iterations per repeat
  bool train_iterations_given = false;
  std::int64_t env_steps = 0;
  int repeats = 1;
  std::string python, reference;  // the PyTorch-Python reference's interpreter and script
};

// Where the sections' results go.
struct SectionOutput {
  // One printed row: what was measured, and its figure (called as soon as it is measured).
  std::function<void(const std::string& what, const std::string& value)> row;
  nlohmann::json json;        // the --json figures
  double learner_median = 0;  // iterations/s of the learner section, when it ran (0 otherwise)
};

struct Section {
  std::string name;
  // Error for a setting that would make the section fail, checked before any section runs
  // (nullptr: none).
  void (*check)(const SectionInput&);
  void (*run)(const SectionInput&, SectionOutput&);
};

// learner, layers, reference, train, act, env, replay.
const std::vector<Section>& sections();

}  // namespace cdacn::bench
