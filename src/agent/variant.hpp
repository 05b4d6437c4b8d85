#pragma once
// A run's variant: the algorithm, the architecture, the actor update rule and how a shared
// torso is trained, with its one text name (the directory name of a grid's runs, the
// "variant" of metrics and config headers; docs/report.md, docs/design.md):
//
//   thesis (section VII):  "C-DACN-<rule>" consolidated, "DACN-<rule>" separate networks
//   references:            ["C-"] "DDPG" | "TD3" ["-<rule>" unless the rule is G]
//
// and "-summed" appended when a shared torso is trained by one Adam on the summed gradient.
// Without LibTorch, so that code which trains nothing (report/) reads run names.
#include <optional>
#include <string>
#include <string_view>

#include "agent/actor_rule.hpp"

namespace cdacn::agent {

enum class Algorithm { Thesis, DDPG, TD3 };

struct Variant {
  Algorithm algorithm = Algorithm::Thesis;
  bool consolidated = true;
  ActorRule rule = ActorRule::Gradient;
  bool summed = false;  // a shared torso trained by one Adam on the summed gradient

  std::string to_string() const;
  // The exact inverse of to_string. Error (one line naming the text) for a name that is not one.
  static Variant parse(std::string_view name);
  static std::optional<Variant> try_parse(std::string_view name);  // nullopt instead of Error

  bool operator==(const Variant&) const = default;
};

}  // namespace cdacn::agent
