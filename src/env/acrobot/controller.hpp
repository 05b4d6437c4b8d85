#pragma once
// The scripted acrobot policy (docs/env/acrobot.md, "Controller"; docs/teachers.md): privileged
// access to the physical state, used for demos and as a teacher. Its own header, so the
// dynamics header does not carry the control law's constants.
#include "env/acrobot/acrobot.hpp"
#include "env/registry.hpp"

namespace cdacn::env {

// The scripted acrobot policy's constants (docs/env/acrobot.md explains the control law).
struct AcrobotControllerGains {
  // Swing-up by energy shaping through collocated partial feedback linearisation: the torque
  // that gives the elbow the acceleration
  //   ddtheta2 = -kp theta2 - kd dtheta2 + ke clip((E_top - E) dtheta1, -pump_max, pump_max).
  double ke = 3.0, kp = 40.0, kd = 5.0, pump_max = 20.0;
  // While E < E_top - bang_margin (and always when the motor cannot hold link 2 against
  // gravity, torque_scale < m2 lc2 g) the swing-up is bang-bang: full torque along dtheta2.
  double bang_margin = 30.0;
  // Balancing: discrete LQR around upright, cost sum x'Qx + r tau^2 with
  // Q = diag(q_angle, q_angle, q_vel, q_vel), switched in when x'Px < catch_cost.
  double q_angle = 10.0, q_vel = 1.0, r = 1.0;
  double catch_cost = 300.0;
};

// Swing-up plus discrete LQR balancing near upright, computed from the env's own config.
// Error if env is not an Acrobot.
Controller make_acrobot_controller(const Env& env);
Controller make_acrobot_controller_with_gains(const Env& env, const AcrobotControllerGains& gains);

}  // namespace cdacn::env
