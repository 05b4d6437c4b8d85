#pragma once
// Everything a training run is: the environment, the observation kind, the agent's
// hyper-parameters (defaults: the thesis's, SPEC section 1) and the protocol (SPEC section 5).
// Read from TOML ([run], [agent], [env] tables), named presets and `--set section.key=value`
// overrides, all validated through one ParamSet so every key has one name, type and range.
#include <cstdint>
#include <string>
#include <vector>

#include "agent/exploration.hpp"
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
  // Pixel torso in channels-last (NHWC) layout: oneDNN's convolutions run 1.2-1.5x faster
  // (docs/benchmarks.md); false gives the NCHW path, which sums in another order.
  bool channels_last = true;
  // "fp32", or "bf16": conv and linear layers in bfloat16 under CPU autocast (LearnerConfig::bf16).
  std::string precision = "fp32";
  std::int64_t checkpoint_every = 10'000;  // iterations between checkpoints (0: only on stop)
  std::string demonstrations;  // teacher file (docs/teachers.md) prefilling replay; "" none
  // [agent]
  std::string rule = "G";
  bool consolidated = true;
  std::string routing = "both";
  // Steps 6 and 7 on a shared torso: "two-adam" (the thesis) or "summed" (agent::TorsoUpdate).
  std::string torso_update = "two-adam";
  double gamma = 0.95;
  double actor_lr = 2.5e-5;
  double critic_lr = 2.5e-5;
  std::int64_t batch_size = 32;
  std::int64_t target_period = 512;  // C (0: no hard copy; then tau must be > 0)
  std::int64_t replay_capacity = 100'000;
  std::int64_t warmup = 32;  // transitions in replay before the first update
  double eps_start = 1.0;
  double eps_end = 0.0;
  std::int64_t eps_decay = 100'000;  // iterations of the linear decay
  double secant_min_step = 1e-2;
  double td_min_norm = 1e-6;
  std::int64_t frames = 4;
  double leaky_slope = 0.01;
  std::int64_t features = 256;     // torso output width (Figure 5: 256)
  std::int64_t head_hidden = 128;  // hidden width of each head (Figure 4: 128)
  // Baseline switches (docs/baselines.md); the defaults are the thesis's agent.
  std::string exploration = "epsilon";  // epsilon, gaussian, ou
  double noise_sigma = 0.1;             // gaussian std / OU sigma
  double ou_theta = 0.15;
  double ou_dt = 1.0;
  std::int64_t random_steps = 0;        // uniform-random actions before the policy acts
  double tau = 0;                       // soft target update rate (0: off)
  bool twin_critics = false;
  std::int64_t policy_delay = 1;
  double target_noise = 0;              // target-policy smoothing std (0: off)
  double target_noise_clip = 0.5;
  double critic_weight_decay = 0;
  double demo_fraction = 0;  // share of every minibatch drawn from the demonstrations (0: prefill only)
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
  agent::ExplorationConfig exploration_config() const;
  nn::NetConfig net_config(std::int64_t obs_dim, std::int64_t action_dim) const;
  // Variant name in the thesis's naming: C-DACN-G, DACN-TD, ...; a run with twin critics is
  // TD3, one with soft targets or noise exploration (and one critic) DDPG; those names get the
  // rule appended unless it is G ("TD3-S") and a "C-" prefix when consolidated. A shared torso
  // trained by one Adam on the summed gradient (agent.torso_update = "summed") adds "-summed".
  std::string variant() const;
  // epsilon at iteration t: linear from eps_start to eps_end over eps_decay iterations.
  double epsilon(std::int64_t t) const;

  std::string to_toml() const;
};

// Named presets (see docs/training.md): "quick", "acrobot-state", "acrobot-pixels",
// "bounce-pixels", "bounce-state", "pendulum-state", and the baselines on Pendulum-v1 "ddpg",
// "td3" (docs/baselines.md).
std::vector<std::string> preset_names();
// Sets the algorithm switches of a baseline ("ddpg" or "td3") on top of any config, keeping its
// environment, step sizes and protocol; Error for another name.
void apply_baseline(TrainConfig& config, const std::string& name);
TrainConfig preset(const std::string& name);  // Error for an unknown name

// The value a key had before it existed, for configs that cdacn recorded (a run's config.toml,
// a checkpoint's copy) without it: agent.torso_update is "summed", the only update there was.
// A recorded config lists every key, so a missing key means it was written before the key.
// Keys without an entry take their default.
const Overrides& legacy_values();

// Reads a TOML file on top of `base`; Error naming the file (and line) on any problem:
// unreadable, malformed, unknown table or key, wrong type, out-of-range value.
void load_toml(TrainConfig& base, const std::string& path);
// The same for TOML text (a checkpoint's copy of its config); `name` stands for the path.
void load_toml_text(TrainConfig& base, const std::string& text, const std::string& name);
// A config that cdacn recorded (file or text): load_toml with legacy_values() for missing keys.
TrainConfig load_recorded_config(const std::string& path);
TrainConfig load_recorded_config_text(const std::string& text, const std::string& name);

}  // namespace cdacn::train
