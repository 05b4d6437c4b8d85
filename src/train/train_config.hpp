#pragma once
// Everything a training run is: the environment, the observation kind, the agent's
// hyper-parameters (defaults: the thesis's, SPEC section 1) and the protocol (SPEC section 5).
// Read from TOML ([run], [agent], [env] tables), named presets and `--set section.key=value`
// overrides, all validated through one ParamSet so every key has one name, type and range.
#include <cstdint>
#include <string>
#include <vector>

#include "agent/learner.hpp"
#include "core/params.hpp"
#include "nn/networks.hpp"

namespace cdacn::train {

struct TrainConfig {
  // [run]
  std::string env = "acrobot";
  std::string observation = "state";  // "state" or "pixels" (4 stacked 84x84 frames)
  std::int64_t seed = 0;
  std::int64_t iterations = 100'000;
  std::int64_t eval_every = 2'000;
  std::int64_t eval_steps = 2'000;
  std::int64_t threads = 0;  // torch intra-op threads; 0 = auto (see resolved_threads)
  // [agent]
  std::string rule = "G";
  bool consolidated = true;
  std::string routing = "both";
  double gamma = 0.95;
  double actor_lr = 2.5e-5;
  double critic_lr = 2.5e-5;
  std::int64_t batch_size = 32;
  std::int64_t target_period = 512;  // C
  std::int64_t replay_capacity = 100'000;
  std::int64_t warmup = 32;  // transitions in replay before the first update
  double eps_start = 1.0;
  double eps_end = 0.0;
  std::int64_t eps_decay = 100'000;  // iterations of the linear decay
  double secant_min_step = 1e-2;
  double td_min_norm = 1e-6;
  std::int64_t frames = 4;
  double leaky_slope = 0.01;
  // [env]: passed to the environment's own settings table (validated by it).
  Overrides env_settings;

  ParamSet params();  // run.* and agent.* keys

  // Applies one dotted key ("agent.rule", "run.seed", "env.dt").
  void set(const std::string& key, const std::string& value);
  // Checks cross-field rules and builds the environment once to validate env.* settings.
  void validate() const;

  bool pixels() const { return observation == "pixels"; }
  // threads, or for 0 the measured best on this 2-core machine (docs/benchmarks.md): 1 for
  // state networks (a second thread only adds overhead), 2 for the conv torso.
  int resolved_threads() const;
  agent::LearnerConfig learner_config() const;
  nn::NetConfig net_config(std::int64_t obs_dim, std::int64_t action_dim) const;
  // Variant name in the thesis's naming: C-DACN-G, DACN-TD, ...
  std::string variant() const;
  // epsilon at iteration t: linear from eps_start to eps_end over eps_decay iterations.
  double epsilon(std::int64_t t) const;

  std::string to_toml() const;
};

// Named presets (see docs/training.md): "quick", "acrobot-state", "acrobot-pixels",
// "bounce-pixels", "bounce-state", "pendulum-state".
std::vector<std::string> preset_names();
TrainConfig preset(const std::string& name);  // Error for an unknown name

// Reads a TOML file on top of `base`; Error naming the file (and line) on any problem:
// unreadable, malformed, unknown table or key, wrong type, out-of-range value.
void load_toml(TrainConfig& base, const std::string& path);

}  // namespace cdacn::train
