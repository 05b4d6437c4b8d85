#pragma once
// Named starting configs (docs/training.md, "Presets"; docs/baselines.md), the baselines'
// switches, and the one mapping from a variant name (agent/variant.hpp) to a config, which
// `cdacn bench --variant` (bench::variant_config) and the grid's runs (train::plan_grid) share.
#include <string>
#include <vector>

#include "agent/variant.hpp"
#include "core/params.hpp"
#include "train/train_config.hpp"

namespace cdacn::train {

// Named presets (see docs/training.md): "quick", "acrobot-state", "acrobot-pixels",
// "bounce-pixels", "bounce-state", "pendulum-state", and the baselines on Pendulum-v1 "ddpg",
// "td3" (docs/baselines.md).
std::vector<std::string> preset_names();
// Sets the algorithm switches of a baseline ("ddpg" or "td3") on top of any config, keeping its
// environment, step sizes and protocol; Error for another name.
void apply_baseline(TrainConfig& config, const std::string& name);
TrainConfig preset(const std::string& name);  // Error for an unknown name

// The variant of a baseline by its preset name: "ddpg" DDPG, "td3" TD3 (separate networks, the
// G rule, as apply_baseline sets them); Error "unknown baseline" for another name.
agent::Variant baseline_variant(const std::string& name);
// `variant` on top of `base` (its environment, observation, step sizes and protocol): for DDPG
// and TD3 the baseline's switches (apply_baseline), then the architecture, the actor rule and,
// for a -summed name, the one-Adam torso update. Error when the result would not be that
// variant ("-summed" without a shared torso). Not validated: the caller adds what it sets.
TrainConfig config_for(const agent::Variant& variant, TrainConfig base);

// What `cdacn train` and Python's cdacn.train build a run from: the preset, then the TOML file
// (if any), then each override in order (`section.key`, value), validated.
TrainConfig resolve_config(const std::string& preset_name, const std::string& config_path,
                           const Overrides& overrides);

}  // namespace cdacn::train
