#include "env/registry.hpp"

#include "core/error.hpp"
#include "env/acrobot/controller.hpp"
#include "env/bounce/controller.hpp"
#include "env/pendulum/controller.hpp"

namespace cdacn::env {

namespace {

// One registry entry from a preset: the factory, the spec and the settings list all start
// from the same config, so they cannot disagree.
template <class EnvT>
EnvInfo entry(std::string name, std::string description, typename EnvT::Config preset,
              std::function<Controller(const Env&)> make_controller) {
  return {std::move(name),
          std::move(description),
          [preset](const Overrides& o) { return build_env<EnvT>(preset, o); },
          [preset](const Overrides& o) { return build_spec<EnvT>(preset, o); },
          [preset] { return describe_config(preset); },
          std::move(make_controller),
          [preset] { return legacy_config(preset); }};
}

}  // namespace

const std::vector<EnvInfo>& registered_envs() {
  static const std::vector<EnvInfo> envs = {
      entry<Acrobot>("acrobot",
                     "the thesis's acrobot: swing up and balance, torque 5a, |dtheta| <= 5",
                     Acrobot::thesis_config(), make_acrobot_controller),
      entry<Acrobot>(
          "acrobot-gymnasium",
          "Gymnasium Acrobot-v1 'book' dynamics (dt 0.2, torque = a) with continuous torque",
          Acrobot::gymnasium_config(), make_acrobot_controller),
      entry<Bounce>("bounce",
                    "the thesis's Breakout look-alike: green blocks +0.5, red -0.5, lost ball -1",
                    Bounce::Config{}, make_bounce_controller),
      entry<Pendulum>("pendulum", "Gymnasium Pendulum-v1, exactly (yardstick, not in the thesis)",
                      Pendulum::Config{}, make_pendulum_controller),
  };
  return envs;
}

const EnvInfo& env_info(std::string_view name) {
  for (const auto& e : registered_envs())
    if (e.name == name) return e;
  std::string known;
  for (const auto& e : registered_envs()) known += (known.empty() ? "" : ", ") + e.name;
  throw Error("unknown environment '" + std::string(name) + "' (known: " + known + ")");
}

std::unique_ptr<Env> make_env(std::string_view name, const Overrides& overrides) {
  return env_info(name).make(overrides);
}

EnvSpec env_spec(std::string_view name, const Overrides& overrides) {
  return env_info(name).spec(overrides);
}

}  // namespace cdacn::env
