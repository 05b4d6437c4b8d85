#pragma once
// Everything a training run is: the environment, the observation kind, the agent's
// hyper-parameters (defaults: the thesis's, section VIII) and the evaluation protocol, with the
// key table every setting goes through and its checks (docs/training.md, "Keys"). Read from
// named presets (train/presets.hpp), TOML files and recorded configs (train/config_file.hpp)
// and `--set section.key=value` overrides.
#include <cstdint>
#include <string>
#include <vector>

#include "agent/exploration.hpp"
#include "agent/learner.hpp"
#include "agent/replay_config.hpp"
#include "agent/variant.hpp"
#include "core/names.hpp"
#include "core/params.hpp"
#include "nn/networks.hpp"

namespace cdacn::train {

enum class Observation { State, Pixels };       // a state vector, or 4 stacked 84x84 frames
const Names<Observation>& observation_names();  // "state", "pixels"
inline std::string to_string(Observation o) { return observation_names().name(o); }

// [run]: what is trained on and the evaluation protocol (thesis section VIII; docs/training.md).
struct RunConfig {
  std::string env = "acrobot";
  Observation observation = Observation::State;
  std::int64_t seed = 0;  // of networks, exploration, replay sampling and environments
  std::int64_t iterations = 100'000;
  std::int64_t eval_every = 2'000;
  std::int64_t eval_steps = 2'000;
  std::int64_t threads = 0;  // torch intra-op threads; 0 = auto (see resolved_threads)
  std::int64_t checkpoint_every = 10'000;  // iterations between checkpoints (0: only on stop)
  std::string demonstrations;  // teacher file (docs/teachers.md) prefilling replay; "" none
};

// A run's configuration is the configs of the modules that run it. Every key of the [run] and
// [agent] tables is declared once, in params(), bound to the field its module reads, with its
// type, range and documentation; TOML files, presets and `--set` all go through it.
struct TrainConfig {
  RunConfig run;
  agent::LearnerConfig learner;          // steps 4-8: discount, step sizes, rule, C, baselines
  nn::NetConfig net;                     // thesis Figures 4 and 5 (sizes from the env: net_config)
  agent::ExplorationConfig exploration;  // step 1: epsilon schedule, or the baselines' noise
  agent::ReplayConfig replay;            // steps 2-3
  Overrides env_settings;                // [env]: the environment's own settings (validated by it)

  ParamSet params();  // run.* and agent.* keys

  // Applies one dotted key ("agent.rule", "run.seed", "env.dt").
  void set(const std::string& key, const std::string& value);
  // Checks the rules that join several keys (warm-up, batch and replay size; target updates;
  // a stable OU noise, theta * dt <= 2) and builds the environment's spec once to validate the
  // env.* settings (each key's own range is checked when it is set).
  void validate() const;

  bool pixels() const { return run.observation == Observation::Pixels; }
  // run.threads, or for 0 the best measured on this 2-core machine (docs/benchmarks.md): 1 for
  // state networks, 2 for the conv torso.
  int resolved_threads() const;
  // The torch intra-op threads to set: resolved_threads(), at most the machine's cores (with a
  // "cdacn: note:" line on stderr, once per process, when it is more). run.threads itself is
  // kept as given, so a config resolves the same way again on the same machine.
  int threads_used() const;
  // The module configs completed with what the run derives: the network's input and output
  // sizes (from the environment), the learner's noise seed (from run.seed).
  nn::NetConfig net_config(std::int64_t obs_dim, std::int64_t action_dim) const;
  agent::LearnerConfig learner_config() const;
  // This run's algorithm in the thesis's naming (C-DACN-G, DACN-TD, ...; TD3 with twin critics,
  // DDPG with soft targets or noise exploration; "-summed" for a shared torso trained by one
  // Adam on the summed gradient): agent::Variant::to_string().
  agent::Variant variant() const;

  std::string to_toml() const;
};

// The [run] and [agent] keys as a Markdown table (key, default, values, meaning), from the
// declarations in TrainConfig::params(); docs/training.md holds it (`cdacn train --print-keys`).
std::string key_table_markdown();

// The value a key had before it existed, for configs that cdacn recorded (a run's config.toml,
// a checkpoint's copy) without it: every key added after the first recorded format, with the
// legacy value its declaration in TrainConfig::params() carries (ParamSet::legacy), in
// declaration order. A recorded config lists every key, so a missing key means it was written
// before the key; a key without a legacy value is required (train/config_file.hpp).
const Overrides& legacy_values();

}  // namespace cdacn::train
