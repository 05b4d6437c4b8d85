#include "env/acrobot.hpp"

#include "core/error.hpp"

namespace cdacn::env {
std::unique_ptr<Env> make_acrobot(const Overrides&) { throw Error("acrobot: not built yet"); }
std::unique_ptr<Env> make_acrobot_gymnasium(const Overrides&) { throw Error("acrobot: not built yet"); }
Controller make_acrobot_controller(const Env&) { throw Error("acrobot: not built yet"); }
}  // namespace cdacn::env
