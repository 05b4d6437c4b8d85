#include "env/bounce.hpp"

#include "core/error.hpp"

namespace cdacn::env {
std::unique_ptr<Env> make_bounce(const Overrides&) { throw Error("bounce: not built yet"); }
Controller make_bounce_controller(const Env&) { throw Error("bounce: not built yet"); }
}  // namespace cdacn::env
