#pragma once
// The environments by name. `make_env("acrobot", {{"dt", "0.02"}})` builds one with its
// preset configuration and the given overrides applied (unknown keys and bad values throw
// Error); `env_spec` gives the same instance's spec without building it, for callers that
// only need sizes or the resolved config. A controller is a scripted policy with privileged
// access to the physical state, used for demos and as a teacher (docs/teachers.md).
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
  std::function<EnvSpec(const Overrides&)> spec;                // make(o)->spec(), unbuilt
  std::function<std::vector<std::string>()> describe_settings;  // one line per setting
  std::function<Controller(const Env&)> make_controller;        // a scripted policy
  // The settings added after runs first recorded this environment's config, each with its
  // legacy value: what a recorded config without the key ran with (ParamSet::legacy).
  std::function<Overrides()> legacy_settings;
};

const std::vector<EnvInfo>& registered_envs();
const EnvInfo& env_info(std::string_view name);  // Error listing known names if unknown
std::unique_ptr<Env> make_env(std::string_view name, const Overrides& overrides = {});
// Equals make_env(name, overrides)->spec(), with the same errors, without an instance.
EnvSpec env_spec(std::string_view name, const Overrides& overrides = {});

// Builds an environment from a preset config and overrides: the helper every env file's
// factory uses. Config must have `ParamSet params()` binding its fields.
template <class EnvT>
std::unique_ptr<Env> build_env(typename EnvT::Config config, const Overrides& overrides) {
  config.params().apply(overrides);
  return std::make_unique<EnvT>(config);
}

// The spec build_env would give, from EnvT::spec_of (which checks what the constructor
// would: an instance's spec is computed by the same function).
template <class EnvT>
EnvSpec build_spec(typename EnvT::Config config, const Overrides& overrides) {
  config.params().apply(overrides);
  return EnvT::spec_of(config);
}

template <class Config>
std::vector<std::string> describe_config(Config config) {
  return config.params().describe();
}

template <class Config>
Overrides legacy_config(Config config) {
  Overrides out;
  const ParamSet params = config.params();  // binds `config`, which outlives it here
  for (const auto& p : params.params())
    if (p.legacy) out.emplace_back(p.name, *p.legacy);
  return out;
}

}  // namespace cdacn::env
