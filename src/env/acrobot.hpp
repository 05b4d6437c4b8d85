#pragma once
// STUB: replaced by the acrobot implementation. Contract used by the registry below.
#include "core/params.hpp"
#include "env/env.hpp"
#include "env/registry.hpp"

namespace cdacn::env {

class Acrobot final : public Env {
 public:
  struct Config {
    double dt = 0.05;
    ParamSet params() {
      ParamSet p("acrobot");
      p.real("dt", dt, 1e-5, 1.0, "time step");
      return p;
    }
  };
  static Config thesis_config() { return {}; }
  static Config gymnasium_config() { return {0.2}; }
};

std::unique_ptr<Env> make_acrobot(const Overrides& overrides);
std::unique_ptr<Env> make_acrobot_gymnasium(const Overrides& overrides);
Controller make_acrobot_controller(const Env& env);

}  // namespace cdacn::env
