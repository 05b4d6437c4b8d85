#pragma once
// Who acts in a video of an environment (cdacn render, demo), by name.
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "env/env.hpp"
#include "env/registry.hpp"

namespace cdacn::video {

// A policy writes the action for the env's current state.
using Policy = std::function<void(const env::Env&, std::span<double>)>;
inline const std::vector<std::string> kPolicies = {"scripted", "random", "zero"};
// scripted: the env's controller (privileged); random: uniform in [-1, 1]^N from an Rng
// seeded from `seed` (independent of the env's own stream); zero: all zeros. Error
// "unknown policy 'x' (known: scripted, random, zero)" for another name.
Policy make_policy(const std::string& name, const env::EnvInfo& info, const env::Env& env,
                   std::uint64_t seed);

}  // namespace cdacn::video
