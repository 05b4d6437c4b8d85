// The scripted pendulum policy (docs/teachers.md, docs/env/pendulum.md): energy pumping while
// the rod is short of the upright energy, a PD catch near the top.
#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "env/pendulum/controller.hpp"

namespace cdacn::env {

Controller make_pendulum_controller(const Env& env) {
  const auto* p = dynamic_cast<const Pendulum*>(&env);
  if (!p) throw Error("the pendulum controller needs a pendulum environment");
  return [](const Env& e, std::span<double> action) {
    const auto& pend = static_cast<const Pendulum&>(e);
    const auto& c = pend.config();
    const auto s = pend.physical_state();
    const double th = angle_normalize(s[0]), w = s[1];
    double u;
    if (std::abs(th) < 0.3) {
      u = -(10.0 * th + 2.0 * w);  // PD catch and hold near the top
    } else {
      // Rod energy relative to upright (inertia m l^2 / 3 about the pivot); pump while short.
      const double energy =
          c.m * c.l * c.l / 6.0 * w * w + c.m * c.g * c.l / 2.0 * (std::cos(th) - 1.0);
      u = energy < 0 ? (w >= 0 ? c.max_torque : -c.max_torque) : -0.5 * w;
    }
    action[0] = std::clamp(u / c.max_torque, -1.0, 1.0);
  };
}

}  // namespace cdacn::env
