#include "agent/actor_rule.hpp"

namespace cdacn::agent {

const Names<ActorRule>& actor_rule_names() {
  static const Names<ActorRule> names("actor rule", {{"S", ActorRule::Sample},
                                                     {"TD", ActorRule::TemporalDifference},
                                                     {"G", ActorRule::Gradient},
                                                     {"H", ActorRule::Hybrid}});
  return names;
}

}  // namespace cdacn::agent
