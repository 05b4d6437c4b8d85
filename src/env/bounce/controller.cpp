// The scripted bounce player (demo GIFs, later a teacher). Its law, in order:
//  1. Ball rising (or already below the paddle's top): keep the paddle under the ball.
//  2. Ball falling: predict where it reaches the paddle's top edge, mirroring its x off the
//     side walls (blocks ignored: a falling ball is usually below them), and move there at
//     full speed (proportional within one step's reach).
//  3. In the step of the contact: try paddle velocities a in {-1, -0.9, ..., 1} on a copy of
//     the game (same config, same physical state): play the step, then let the ball fly
//     until it comes back down below the blocks; the value of a is the reward collected
//     (green +0.5, red -0.5 each), minus 0.01 |a|, and -inf if the paddle misses. Take the
//     best. The look-ahead is exact (the env's own physics), so the aim is as good as the
//     friction allows; it is myopic (one rally ahead).
#include <algorithm>
#include <cmath>
#include <vector>

#include "core/error.hpp"
#include "env/bounce/controller.hpp"

namespace cdacn::env {

namespace {

constexpr int kLookahead = 400;  // steps a look-ahead may take (a rally is ~60)

// Where a point that moved freely to x ends up between mirrors at lo and hi (the side walls
// reflect the ball's x like mirrors).
double fold(double x, double lo, double hi) {
  const double span = hi - lo;
  if (span <= 0) return lo;
  double u = std::fmod(x - lo, 2 * span);
  if (u < 0) u += 2 * span;
  return u <= span ? lo + u : lo + 2 * span - u;
}

double toward(double target, double paddle_x, const Bounce::Config& c) {
  if (c.paddle_speed <= 0) return 0.0;
  return std::clamp((target - paddle_x) / c.paddle_speed, -1.0, 1.0);
}

// The value of a paddle velocity: play the contact step with it on a copy of the game, then
// let the ball fly (paddle still) until it comes back down below the blocks; the reward
// collected on the way (green +, red -) is the value, or nothing if the paddle misses.
double aim_value(const Bounce& b, Bounce& sim, const std::vector<double>& state, double a) {
  sim.set_physical_state(state);
  const double action[1] = {a};
  const double none[1] = {0.0};
  const auto hits = sim.stats().paddle_hits;
  StepResult r = sim.step(action);
  if (sim.stats().paddle_hits == hits) return -1e9;  // missed the ball
  const auto& c = b.config();
  const double below = b.block_rect(b.block_count() - 1).y1 + c.ball_radius;
  double value = r.reward;
  for (int t = 0; t < kLookahead && !r.done(); ++t) {
    if (sim.ball_vy() > 0 && sim.ball_y() > below) break;  // on its way back to the paddle
    r = sim.step(none);
    value += r.reward;
  }
  return value;
}

double scripted_action(const Bounce& b) {
  const auto& c = b.config();
  const double r = c.ball_radius;
  const double x = b.ball_x(), y = b.ball_y(), vx = b.ball_vx(), vy = b.ball_vy();
  const double px = b.paddle_x();
  const double contact_y = c.paddle_y - r;
  if (vy <= 0 || y > contact_y) return toward(x, px, c);
  const double steps = (contact_y - y) / vy;
  const double land = fold(x + vx * steps, r, c.width - r);
  if (steps > 1.0) return toward(land, px, c);
  // The contact happens during this step: choose the paddle velocity that aims best, by
  // trying each on a copy of the game (one per decision, about 30 per episode).
  Bounce::Config sim_config = c;
  sim_config.max_episode_steps = 1'000'000'000;  // the look-ahead must not be truncated
  Bounce sim(sim_config);
  const auto state = b.physical_state();
  double best_a = toward(land, px, c), best_value = -1e9;
  for (int k = -10; k <= 10; ++k) {
    const double a = k / 10.0;
    const double value = aim_value(b, sim, state, a) - 0.01 * std::abs(a);  // prefer calm
    if (value > best_value) {
      best_value = value;
      best_a = a;
    }
  }
  return best_a;
}

}  // namespace

Controller make_bounce_controller(const Env& env) {
  if (!dynamic_cast<const Bounce*>(&env))
    throw Error("the bounce controller needs a bounce environment, got '" + env.spec().name + "'");
  return [](const Env& e, std::span<double> action) {
    const auto* b = dynamic_cast<const Bounce*>(&e);
    if (!b)
      throw Error("the bounce controller needs a bounce environment, got '" + e.spec().name + "'");
    action[0] = scripted_action(*b);
  };
}

}  // namespace cdacn::env
