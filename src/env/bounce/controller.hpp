#pragma once
// The scripted bounce player (docs/env/bounce.md, docs/teachers.md): privileged access to the
// physical state, used for demos and as a teacher; kept apart from the game's rules.
#include "env/bounce/bounce.hpp"
#include "env/registry.hpp"

namespace cdacn::env {

// A paddle that predicts where the ball will reach it (mirroring off the side walls) and, in
// the step of the contact, picks the paddle velocity whose friction sends the ball towards a
// green block (see docs/env/bounce.md). Error if env is not a Bounce.
Controller make_bounce_controller(const Env& env);

}  // namespace cdacn::env
