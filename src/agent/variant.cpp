#include "agent/variant.hpp"

#include "core/error.hpp"

namespace cdacn::agent {

namespace {

constexpr std::string_view kSummed = "-summed";

// Removes `prefix` from the front of `s` if it is there.
bool consume_prefix(std::string_view& s, std::string_view prefix) {
  if (!s.starts_with(prefix)) return false;
  s.remove_prefix(prefix.size());
  return true;
}

// The rule named by `text` exactly, or nullopt.
std::optional<ActorRule> rule_named(std::string_view text) {
  for (const std::string& label : actor_rule_names().labels())
    if (label == text) return actor_rule_names().parse(label);
  return std::nullopt;
}

}  // namespace

std::string Variant::to_string() const {
  const std::string mode = summed ? std::string(kSummed) : "";
  const std::string rule_name = agent::to_string(rule);
  if (algorithm == Algorithm::Thesis)
    return std::string(consolidated ? "C-DACN-" : "DACN-") + rule_name + mode;
  return std::string(consolidated ? "C-" : "") + (algorithm == Algorithm::TD3 ? "TD3" : "DDPG") +
         (rule == ActorRule::Gradient ? "" : "-" + rule_name) + mode;
}

std::optional<Variant> Variant::try_parse(std::string_view name) {
  Variant v;
  std::string_view rest = name;
  if (rest.ends_with(kSummed)) {
    v.summed = true;
    rest.remove_suffix(kSummed.size());
  }
  v.consolidated = consume_prefix(rest, "C-");
  if (consume_prefix(rest, "DACN-")) {
    v.algorithm = Algorithm::Thesis;
    const auto rule = rule_named(rest);  // the rule is always written
    if (!rule) return std::nullopt;
    v.rule = *rule;
    return v;
  }
  if (consume_prefix(rest, "DDPG"))
    v.algorithm = Algorithm::DDPG;
  else if (consume_prefix(rest, "TD3"))
    v.algorithm = Algorithm::TD3;
  else
    return std::nullopt;
  if (rest.empty()) return v;  // rule G is not written
  if (!consume_prefix(rest, "-")) return std::nullopt;
  const auto rule = rule_named(rest);
  if (!rule || *rule == ActorRule::Gradient) return std::nullopt;  // "DDPG-G" is spelt "DDPG"
  v.rule = *rule;
  return v;
}

Variant Variant::parse(std::string_view name) {
  if (const auto v = try_parse(name)) return *v;
  throw Error("unknown variant '" + std::string(name) +
              "' (expected C-DACN-<rule>, DACN-<rule>, [C-]DDPG[-<rule>] or [C-]TD3[-<rule>], "
              "rule " +
              actor_rule_names().known(", ") +
              " (G not written for DDPG and TD3), "
              "optionally followed by -summed)");
}

}  // namespace cdacn::agent
