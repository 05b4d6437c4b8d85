#pragma once
// The scripted pendulum policy (docs/teachers.md): privileged access to the physical state,
// used for demos and as a teacher; kept apart from the dynamics.
#include "env/pendulum/pendulum.hpp"
#include "env/registry.hpp"

namespace cdacn::env {

// Energy-pumping swing-up with a PD catch near the top (docs/teachers.md, "Pendulum").
Controller make_pendulum_controller(const Env& env);

}  // namespace cdacn::env
