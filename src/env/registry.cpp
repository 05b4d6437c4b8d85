#include "env/registry.hpp"

#include "core/error.hpp"
#include "env/acrobot/controller.hpp"
#include "env/bounce/controller.hpp"
#include "env/pendulum/controller.hpp"

namespace cdacn::env {

const std::vector<EnvInfo>& registered_envs() {
  static const std::vector<EnvInfo> envs = {
      {"acrobot", "the thesis's acrobot: swing up and balance, torque 5a, |dtheta| <= 5",
       make_acrobot, [] { return describe_config(Acrobot::thesis_config()); },
       make_acrobot_controller},
      {"acrobot-gymnasium",
       "Gymnasium Acrobot-v1 'book' dynamics (dt 0.2, torque = a) with continuous torque",
       make_acrobot_gymnasium, [] { return describe_config(Acrobot::gymnasium_config()); },
       make_acrobot_controller},
      {"bounce", "the thesis's Breakout look-alike: green blocks +0.5, red -0.5, lost ball -1",
       make_bounce, [] { return describe_config(Bounce::Config{}); }, make_bounce_controller},
      {"pendulum", "Gymnasium Pendulum-v1, exactly (yardstick, not in the thesis)", make_pendulum,
       [] { return describe_config(Pendulum::Config{}); }, make_pendulum_controller},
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

}  // namespace cdacn::env
