#pragma once
// STUB: replaced by the bounce implementation. Contract used by the registry below.
#include "core/params.hpp"
#include "env/env.hpp"
#include "env/registry.hpp"

namespace cdacn::env {

class Bounce final : public Env {
 public:
  struct Config {
    double dt = 0.05;
    ParamSet params() {
      ParamSet p("bounce");
      p.real("dt", dt, 1e-5, 1.0, "time step");
      return p;
    }
  };
};

std::unique_ptr<Env> make_bounce(const Overrides& overrides);
Controller make_bounce_controller(const Env& env);

}  // namespace cdacn::env
