#pragma once
// The environments by name. `make_env("acrobot", {{"dt", "0.02"}})` builds one with its
// preset configuration and the given overrides applied (unknown keys and bad values throw
// Error). A controller is a scripted policy with privileged access to the physical state,
// used for demos and (later) as a teacher.
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/params.hpp"
#include "env/env.hpp"

namespace cdacn::env {

// Writes the action for the environment's current state into `action`.
using Controller = std::function<void(const Env& env, std::span<double> action)>;

struct EnvInfo {
  std::string name;
  std::string description;
  std::function<std::unique_ptr<Env>(const Overrides&)> make;
  std::function<std::vector<std::string>()> describe_settings;  // one line per setting
  std::function<Controller(const Env&)> make_controller;        // a scripted policy
};

const std::vector<EnvInfo>& registered_envs();
const EnvInfo& env_info(std::string_view name);  // Error listing known names if unknown
std::unique_ptr<Env> make_env(std::string_view name, const Overrides& overrides = {});

// Builds an environment from a preset config and overrides: the helper every env file's
// factory uses. Config must have `ParamSet params()` binding its fields.
template <class EnvT>
std::unique_ptr<Env> build_env(typename EnvT::Config config, const Overrides& overrides) {
  config.params().apply(overrides);
  return std::make_unique<EnvT>(config);
}

template <class Config>
std::vector<std::string> describe_config(Config config) {
  return config.params().describe();
}

}  // namespace cdacn::env
