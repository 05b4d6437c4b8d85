#pragma once
// The names of the thesis's four actor update rules (thesis section VII.A-D; docs/design.md):
// S, the sample rule (eq. 2: towards a replayed action that the critic rates higher, along the
// secant's slope); TD (eq. 3); G, the gradient rule (eq. 4); H, the hybrid (eq. 5). Without
// LibTorch, so that run names can be parsed by code that trains nothing (report/).
#include <string>
#include <string_view>

#include "core/names.hpp"

namespace cdacn::agent {

enum class ActorRule { Sample, TemporalDifference, Gradient, Hybrid };

const Names<ActorRule>& actor_rule_names();  // "S", "TD", "G", "H"
inline ActorRule parse_actor_rule(std::string_view name) { return actor_rule_names().parse(name); }
inline std::string to_string(ActorRule rule) { return actor_rule_names().name(rule); }

}  // namespace cdacn::agent
