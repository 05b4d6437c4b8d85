// Bounce, checked from constructed situations (set_physical_state) with values derived by hand
// from the preset geometry (docs/env/bounce.md):
//   box 80 x 82 (x right, y down), ball a square of half side r = 1, paddle 12 wide with its
//   top at y = 76 (the ball lands when its centre reaches y = 75), ball speed 2 after a paddle
//   contact, paddle speed 3, friction 0.5, min |vy| = 0.35 * speed.
//   Blocks: 4 rows x 8 columns of 10 x 4 cells from y = 10, inset 0.5 (1-unit gaps): block
//   (row, col) = [10 col + 0.5, 10 col + 9.5] x [10 + 4 row + 0.5, 10 + 4 row + 3.5], index
//   row * 8 + col. The ball's centre touches it at 1 unit (r) outside that rectangle.
//   Serve: centre (40, 41), vy in [1, 1.6], vx in [-0.8, 0.8]. Max speed per component 2.
//   84x84 frame: 1 px per unit, world (x, y) is pixel (x + 2, y + 2) (2-unit walls).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "core/error.hpp"
#include "env/bounce/bounce.hpp"
#include "env/bounce/controller.hpp"
#include "env/env_checker.hpp"
#include "env/pendulum/pendulum.hpp"
#include "env/registry.hpp"

namespace cdacn::env {
namespace {

constexpr int kRows = 4, kCols = 8, kBlocks = kRows * kCols;

int index(int row, int col) { return row * kCols + col; }

std::unique_ptr<Bounce> make(const Overrides& o = {}) {
  auto env = make_bounce(o);
  return std::unique_ptr<Bounce>(static_cast<Bounce*>(env.release()));
}

// A full physical state: ball, paddle, and the given blocks (all others broken).
std::vector<double> state(double x, double y, double vx, double vy, double paddle,
                          std::vector<std::pair<int, Bounce::Block>> blocks = {},
                          int n_blocks = kBlocks) {
  std::vector<double> s = {x, y, vx, vy, paddle};
  s.resize(Bounce::kStateHead + n_blocks, 0.0);
  for (auto [i, code] : blocks) s[Bounce::kStateHead + i] = code;
  return s;
}

StepResult step(Env& env, double a) { return env.step(std::vector<double>{a}); }

int count(const Bounce& b, Bounce::Block code) {
  int n = 0;
  for (std::size_t i = 0; i < b.block_count(); ++i) n += b.block(i) == code;
  return n;
}

// --- reward events ---------------------------------------------------------------------

TEST(Bounce, GreenBlockGivesPlusHalfBreaksAndReflects) {
  auto env = make();
  env->reset(0);
  // Ball under block (3, 3) (bottom face y = 25.5) rising at 2: touches at y = 26.5 after
  // 0.75 step, comes back down for the remaining 0.25: y = 27. (0, 0) keeps a green alive.
  env->set_physical_state(
      state(35, 28, 0, -2, 10, {{index(3, 3), Bounce::kGreen}, {0, Bounce::kGreen}}));
  // Block (3, 3) covers pixels x 32..40, y 24..26 of the 84x84 frame.
  std::vector<std::uint8_t> frame(kPixelCount);
  env->render_gray(frame);
  EXPECT_EQ(frame[25 * kPixelSize + 36], render::luma(Bounce::palette().green));
  const auto r = step(*env, 0);
  EXPECT_DOUBLE_EQ(r.reward, 0.5);
  EXPECT_EQ(env->block(3, 3), Bounce::kBroken);
  EXPECT_EQ(env->block(0, 0), Bounce::kGreen);
  env->render_gray(frame);  // the cached layer follows the break
  EXPECT_EQ(frame[25 * kPixelSize + 36], render::luma(Bounce::palette().background));
  EXPECT_DOUBLE_EQ(env->ball_y(), 27.0);
  EXPECT_DOUBLE_EQ(env->ball_vy(), 2.0);
  EXPECT_DOUBLE_EQ(env->ball_x(), 35.0);
  EXPECT_EQ(env->stats().greens_hit, 1);
  // The block is gone: the next rising ball passes where it was.
  env->set_physical_state(state(35, 28, 0, -2, 10, {{0, Bounce::kGreen}}));
  EXPECT_DOUBLE_EQ(step(*env, 0).reward, 0.0);
  EXPECT_DOUBLE_EQ(env->ball_y(), 26.0);
}

TEST(Bounce, RedBlockGivesMinusHalfAndBreaks) {
  auto env = make();
  env->reset(0);
  env->set_physical_state(
      state(35, 28, 0, -2, 10, {{index(3, 3), Bounce::kRed}, {0, Bounce::kGreen}}));
  const auto r = step(*env, 0);
  EXPECT_DOUBLE_EQ(r.reward, -0.5);
  EXPECT_EQ(env->block(3, 3), Bounce::kBroken);
  EXPECT_DOUBLE_EQ(env->ball_vy(), 2.0);
  EXPECT_EQ(env->stats().reds_hit, 1);
}

TEST(Bounce, SideHitFlipsOnlyVx) {
  auto env = make();
  env->reset(0);
  // Ball left of block (3, 3) (left face x = 30.5) at the height of its middle, moving right
  // at 2: touches at x = 29.5 after 0.25, back 1.5: x = 28; y = 24 + 0.5.
  env->set_physical_state(
      state(29, 24, 2, 0.5, 10, {{index(3, 3), Bounce::kGreen}, {0, Bounce::kGreen}}));
  EXPECT_DOUBLE_EQ(step(*env, 0).reward, 0.5);
  EXPECT_DOUBLE_EQ(env->ball_x(), 28.0);
  EXPECT_DOUBLE_EQ(env->ball_vx(), -2.0);
  EXPECT_DOUBLE_EQ(env->ball_vy(), 0.5);
  EXPECT_DOUBLE_EQ(env->ball_y(), 24.5);
}

TEST(Bounce, LostBallGivesMinusOneAndReserves) {
  auto env = make();
  env->reset(0);
  // Ball below the paddle's top (paddle far left anyway), falling: it is gone when its top
  // passes y = 82, i.e. its centre reaches 83, after 0.25 step.
  env->set_physical_state(state(40, 82.5, 0.3, 2, 10, {{0, Bounce::kGreen}}));
  const auto r = step(*env, 0);
  EXPECT_DOUBLE_EQ(r.reward, -1.0);
  EXPECT_FALSE(r.done());  // the thesis has no termination
  EXPECT_DOUBLE_EQ(env->ball_x(), 40.0);
  EXPECT_DOUBLE_EQ(env->ball_y(), 41.0);
  EXPECT_GE(env->ball_vy(), 1.0);
  EXPECT_LE(env->ball_vy(), 1.6);
  EXPECT_LE(std::abs(env->ball_vx()), 0.8);
  EXPECT_EQ(env->stats().balls_lost, 1);
}

TEST(Bounce, TwoEventsInOneStepSum) {
  // Speed 6 lets the ball cross the hole left by block (2, 3) twice in one step: the hole
  // between (1, 3) (bottom 17.5) and (3, 3) (top 22.5) leaves the centre [18.5, 21.5].
  // From y = 20 rising at 5: up 1.5 (t 0.3), down 3 (t 0.9), up 0.5: y = 21, vy = -5.
  auto env = make({{"ball_speed", "6"}});
  env->reset(0);
  env->set_physical_state(
      state(35, 20, 0, -5, 10,
            {{index(1, 3), Bounce::kGreen}, {index(3, 3), Bounce::kGreen}, {0, Bounce::kGreen}}));
  EXPECT_DOUBLE_EQ(step(*env, 0).reward, 1.0);  // no single event gives 1.0
  EXPECT_DOUBLE_EQ(env->ball_y(), 21.0);
  EXPECT_DOUBLE_EQ(env->ball_vy(), -5.0);
  EXPECT_EQ(env->block(1, 3), Bounce::kBroken);
  EXPECT_EQ(env->block(3, 3), Bounce::kBroken);

  // Green above, red below: +0.5 - 0.5 = 0 with both events counted.
  env->reset(0);
  env->set_physical_state(
      state(35, 20, 0, -5, 10,
            {{index(1, 3), Bounce::kGreen}, {index(3, 3), Bounce::kRed}, {0, Bounce::kGreen}}));
  EXPECT_DOUBLE_EQ(step(*env, 0).reward, 0.0);
  EXPECT_EQ(env->stats().greens_hit, 1);
  EXPECT_EQ(env->stats().reds_hit, 1);
}

// --- serve -----------------------------------------------------------------------------

TEST(Bounce, ServeFromCentreDownwardWithSmallerSideways) {
  auto env = make();
  double vx_lo = 1e9, vx_hi = -1e9, vy_lo = 1e9, vy_hi = -1e9;
  auto check = [&](const Bounce& b) {
    EXPECT_DOUBLE_EQ(b.ball_x(), 40.0);
    EXPECT_DOUBLE_EQ(b.ball_y(), 41.0);
    EXPECT_GE(b.ball_vy(), 1.0);
    EXPECT_LE(b.ball_vy(), 1.6);
    EXPECT_LE(std::abs(b.ball_vx()), 0.8);
    EXPECT_LT(std::abs(b.ball_vx()), b.ball_vy());
    vx_lo = std::min(vx_lo, b.ball_vx());
    vx_hi = std::max(vx_hi, b.ball_vx());
    vy_lo = std::min(vy_lo, b.ball_vy());
    vy_hi = std::max(vy_hi, b.ball_vy());
  };
  for (std::uint64_t seed = 0; seed < 500; ++seed) {
    env->reset(seed);
    check(*env);
    // And the re-serve after a lost ball.
    env->set_physical_state(std::vector<double>{40, 82.9, 0, 2, 10});
    ASSERT_DOUBLE_EQ(step(*env, 0).reward, -1.0);
    check(*env);
  }
  // The draws really are random and cover their ranges (both sides).
  EXPECT_LT(vx_lo, -0.7);
  EXPECT_GT(vx_hi, 0.7);
  EXPECT_LT(vy_lo, 1.05);
  EXPECT_GT(vy_hi, 1.55);
}

// --- walls -----------------------------------------------------------------------------

TEST(Bounce, WallsReflectAndKeepTheBallInside) {
  auto env = make();
  env->reset(0);
  // Left: the centre can reach x = 1; from 1.5 at -2 it travels 0.5 in, 1.5 out: x = 2.5.
  env->set_physical_state(std::vector<double>{1.5, 40, -2, 0.5, 40});
  step(*env, 0);
  EXPECT_DOUBLE_EQ(env->ball_x(), 2.5);
  EXPECT_DOUBLE_EQ(env->ball_vx(), 2.0);
  EXPECT_DOUBLE_EQ(env->ball_y(), 40.5);
  // Right: the centre can reach x = 79.
  env->set_physical_state(std::vector<double>{78.5, 40, 2, 0.5, 40});
  step(*env, 0);
  EXPECT_DOUBLE_EQ(env->ball_x(), 77.5);
  EXPECT_DOUBLE_EQ(env->ball_vx(), -2.0);
  // Top: the centre can reach y = 1.
  env->set_physical_state(std::vector<double>{40, 1.5, 0.5, -2, 40});
  step(*env, 0);
  EXPECT_DOUBLE_EQ(env->ball_y(), 2.5);
  EXPECT_DOUBLE_EQ(env->ball_vy(), 2.0);
  EXPECT_DOUBLE_EQ(env->ball_x(), 40.5);
  // Top-left corner: both components flip.
  env->set_physical_state(std::vector<double>{1.5, 1.5, -2, -2, 40});
  step(*env, 0);
  EXPECT_DOUBLE_EQ(env->ball_x(), 2.5);
  EXPECT_DOUBLE_EQ(env->ball_y(), 2.5);
  EXPECT_DOUBLE_EQ(env->ball_vx(), 2.0);
  EXPECT_DOUBLE_EQ(env->ball_vy(), 2.0);

  // Random play: the ball never leaves the box except downward (where it is re-served).
  Rng rng(7);
  env->reset(1);
  for (int t = 0; t < 100'000; ++t) {
    const auto r = step(*env, rng.uniform(-1, 1));
    ASSERT_GE(env->ball_x(), 1.0);
    ASSERT_LE(env->ball_x(), 79.0);
    ASSERT_GE(env->ball_y(), 1.0);
    ASSERT_LT(env->ball_y(), 83.0);
    if (r.done()) env->reset();
  }
}

// --- paddle ----------------------------------------------------------------------------

TEST(Bounce, PaddleFrictionSteersTheBall) {
  auto env = make();
  // Ball straight down over the paddle centre, landing (y = 75) half-way through the step.
  auto hit = [&](double vx, double a) {
    env->reset(0);
    env->set_physical_state(std::vector<double>{40, 74, vx, 2, 40});
    step(*env, a);
    EXPECT_EQ(env->stats().paddle_hits, 1);
    EXPECT_LT(env->ball_vy(), 0.0);
    EXPECT_NEAR(std::hypot(env->ball_vx(), env->ball_vy()), 2.0, 1e-12);  // ball_speed
    return Bounce::Velocity{env->ball_vx(), env->ball_vy()};
  };
  // Still paddle: straight back up.
  auto v = hit(0, 0);
  EXPECT_DOUBLE_EQ(v.vx, 0.0);
  EXPECT_DOUBLE_EQ(v.vy, -2.0);
  EXPECT_DOUBLE_EQ(env->ball_y(), 74.0);
  // Paddle moving right at 3: vx = 0.5 * 3 = 1.5, (1.5, -2) rescaled to speed 2.
  v = hit(0, 1);
  EXPECT_DOUBLE_EQ(v.vx, 1.2);
  EXPECT_DOUBLE_EQ(v.vy, -1.6);
  v = hit(0, -1);
  EXPECT_DOUBLE_EQ(v.vx, -1.2);
  EXPECT_DOUBLE_EQ(v.vy, -1.6);
  // An oblique ball: a still paddle keeps its angle (vx / |vy| = 0.4); moving right opens it
  // to the right, moving left turns it back.
  v = hit(0.8, 0);
  EXPECT_NEAR(v.vx / -v.vy, 0.4, 1e-12);
  v = hit(0.8, 1);
  EXPECT_NEAR(v.vx / -v.vy, (0.8 + 1.5) / 2, 1e-12);
  v = hit(0.8, -1);
  EXPECT_NEAR(v.vx / -v.vy, (0.8 - 1.5) / 2, 1e-12);
}

TEST(Bounce, PaddleNeverSendsTheBallFlat) {
  // Friction 2 at paddle speed 3: vx = 6, vy = -2 would leave at 18 degrees; the minimum
  // |vy| = 0.35 * 2 = 0.7 holds it at vx = sqrt(4 - 0.49).
  auto env = make({{"friction", "2"}});
  env->reset(0);
  env->set_physical_state(std::vector<double>{40, 74, 0, 2, 40});
  step(*env, 1);
  EXPECT_DOUBLE_EQ(env->ball_vy(), -0.7);
  EXPECT_DOUBLE_EQ(env->ball_vx(), std::sqrt(4 - 0.49));
}

TEST(Bounce, BallBesideThePaddleFalls) {
  auto env = make();
  env->reset(0);
  // Paddle [34, 46]; the ball at x = 48 (its left edge 47) is clear of the paddle.
  env->set_physical_state(std::vector<double>{48, 74, 0, 2, 40});
  step(*env, 0);
  EXPECT_EQ(env->stats().paddle_hits, 0);
  EXPECT_DOUBLE_EQ(env->ball_y(), 76.0);
  // At x = 46.9 its square still overlaps the paddle's: it bounces.
  env->set_physical_state(std::vector<double>{46.9, 74, 0, 2, 40});
  step(*env, 0);
  EXPECT_EQ(env->stats().paddle_hits, 1);
  // The moving paddle catches a ball its start position would have missed: from 40 moving
  // right 3, it is at 41.5 when the ball lands half-way; 48.3 - 41.5 = 6.8 < 7.
  env->set_physical_state(std::vector<double>{48.3, 74, 0, 2, 40});
  step(*env, 1);
  EXPECT_EQ(env->stats().paddle_hits, 2);
}

TEST(Bounce, PaddleMovesByActionAndStopsAtTheWalls) {
  auto env = make();
  env->reset(0);
  env->set_physical_state(std::vector<double>{40, 40, 0, -1, 40});
  step(*env, 0.5);
  EXPECT_DOUBLE_EQ(env->paddle_x(), 41.5);
  step(*env, 7.0);  // clipped to 1
  EXPECT_DOUBLE_EQ(env->paddle_x(), 44.5);
  env->set_physical_state(std::vector<double>{40, 40, 0, -1, 8});
  for (int i = 0; i < 3; ++i) step(*env, -1);
  EXPECT_DOUBLE_EQ(env->paddle_x(), 6.0);  // half its width from the left wall
  env->set_physical_state(std::vector<double>{40, 40, 0, -1, 72});
  for (int i = 0; i < 3; ++i) step(*env, 1);
  EXPECT_DOUBLE_EQ(env->paddle_x(), 74.0);
}

// --- tunnelling ------------------------------------------------------------------------

TEST(Bounce, NoTunnellingAtMaxSpeed) {
  // Preset max speed (2 per component): a diagonal ball into a block's corner region.
  {
    auto env = make();
    env->reset(0);
    env->set_physical_state(
        state(29.4, 26.6, 2, -2, 10, {{index(3, 3), Bounce::kGreen}, {0, Bounce::kGreen}}));
    EXPECT_DOUBLE_EQ(step(*env, 0).reward, 0.5);
  }
  // Speed 50, far more than a block (3), the paddle (2) or a step's worth of anything.
  auto env = make({{"ball_speed", "50"}});
  env->reset(0);
  // Block: rising at 40 from y = 30 touches y = 26.5 at t = 0.0875, then 36.5 down: y = 63.
  env->set_physical_state(
      state(35, 30, 0, -40, 10, {{index(3, 3), Bounce::kGreen}, {0, Bounce::kGreen}}));
  EXPECT_DOUBLE_EQ(step(*env, 0).reward, 0.5);
  EXPECT_DOUBLE_EQ(env->ball_y(), 63.0);
  EXPECT_DOUBLE_EQ(env->ball_vy(), 40.0);
  // Paddle: falling at 40 from y = 40 lands at t = 0.875, leaves at speed 50: y = 68.75.
  env->set_physical_state(std::vector<double>{40, 40, 0, 40, 40});
  EXPECT_DOUBLE_EQ(step(*env, 0).reward, 0.0);
  EXPECT_EQ(env->stats().paddle_hits, 1);
  EXPECT_DOUBLE_EQ(env->ball_y(), 68.75);
  // Wall: x = 10 at -40 touches x = 1 at t = 0.225, then 31 back: x = 32.
  env->set_physical_state(std::vector<double>{10, 40, -40, 0, 40});
  step(*env, 0);
  EXPECT_DOUBLE_EQ(env->ball_x(), 32.0);
  EXPECT_DOUBLE_EQ(env->ball_vx(), 40.0);
}

// True if the square ball moving on the straight segment a -> b overlaps the inside of the
// rectangle (grown by r), checked by fine sampling, independently of the env's swept test.
bool segment_enters(double ax, double ay, double bx, double by, Bounce::Rect q, double r) {
  for (int i = 0; i <= 2000; ++i) {
    const double t = i / 2000.0, x = ax + (bx - ax) * t, y = ay + (by - ay) * t;
    if (x > q.x0 - r + 1e-6 && x < q.x1 + r - 1e-6 && y > q.y0 - r + 1e-6 && y < q.y1 + r - 1e-6)
      return true;
  }
  return false;
}

TEST(Bounce, FastBallNeverPassesThroughAnything) {
  // A ball at up to 30 units per step (ten block heights); whenever a step ends with the
  // velocity unchanged the ball flew straight, and that path must not cross an intact
  // block or land through the paddle's top.
  auto env = make({{"ball_speed", "30"},
                   {"serve_vy_min", "10"},
                   {"serve_vy_max", "20"},
                   {"serve_vx_max", "8"}});
  Rng rng(11);
  env->reset(3);
  int straight = 0;
  for (int t = 0; t < 20'000; ++t) {
    const auto before = env->physical_state();
    const auto r = step(*env, rng.uniform(-1, 1));
    ASSERT_GE(env->ball_x(), 1.0);
    ASSERT_LE(env->ball_x(), 79.0);
    ASSERT_GE(env->ball_y(), 1.0);
    if (r.done()) {
      env->reset();
      continue;
    }
    if (env->ball_vx() != before[2] || env->ball_vy() != before[3] || r.reward != 0) continue;
    ++straight;
    for (std::size_t i = 0; i < env->block_count(); ++i) {
      if (before[Bounce::kStateHead + i] == 0.0) continue;  // broken
      ASSERT_FALSE(segment_enters(before[0], before[1], env->ball_x(), env->ball_y(),
                                  env->block_rect(i), 1.0))
          << "step " << t << " passed through block " << i;
    }
    // Falling past the paddle's top (y 75) while over it would have been a contact.
    const double y0 = before[1], y1 = env->ball_y();
    if (before[3] > 0 && y0 <= 75 && y1 > 75) {
      const double f = (75 - y0) / (y1 - y0);
      const double bx = before[0] + (env->ball_x() - before[0]) * f;
      const double px = before[4] + (env->paddle_x() - before[4]) * f;
      ASSERT_GT(std::abs(bx - px), 7.0 - 1e-9) << "step " << t << " passed through the paddle";
    }
  }
  EXPECT_GT(straight, 1000);  // the check ran on many steps
}

// --- pictures --------------------------------------------------------------------------

TEST(Bounce, GrayFrameKeepsEverythingApart) {
  auto env = make();
  env->reset(0);
  // Green (0, 0) = [0.5, 9.5] x [10.5, 13.5], red (0, 1) = [10.5, 19.5] x same; (0, 2) broken.
  // Ball [39, 41] x [49, 51]; paddle [54, 66] x [76, 78].
  env->set_physical_state(
      state(40, 50, 0, 0, 60, {{index(0, 0), Bounce::kGreen}, {index(0, 1), Bounce::kRed}}));
  std::vector<std::uint8_t> g(kPixelCount);
  env->render_gray(g);
  auto at = [&](int px, int py) { return static_cast<int>(g[py * kPixelSize + px]); };
  const int green = at(7, 14), red = at(17, 14), ball = at(41, 51), paddle = at(62, 78),
            background = at(42, 32);
  // The ball is exactly 2x2 pixels: (41..42, 51..52).
  EXPECT_EQ(at(42, 52), ball);
  EXPECT_NE(at(40, 51), ball);
  EXPECT_NE(at(43, 51), ball);
  EXPECT_NE(at(41, 50), ball);
  EXPECT_NE(at(41, 53), ball);
  EXPECT_EQ(at(27, 14), background);  // the broken block (0, 2)
  EXPECT_EQ(at(11, 14), background);  // the gap between (0, 0) and (0, 1)
  EXPECT_EQ(at(0, 40), at(83, 40));   // left and right walls
  EXPECT_EQ(at(0, 40), at(40, 0));    // top wall
  const int wall = at(0, 40);
  const std::vector<int> levels = {green, red, ball, paddle, background, wall};
  for (std::size_t i = 0; i < levels.size(); ++i)
    for (std::size_t j = i + 1; j < levels.size(); ++j)
      EXPECT_GE(std::abs(levels[i] - levels[j]), 40) << "levels " << i << " and " << j;
  // The gray frame is the luma of the colour frame (4 px per unit, pixel centres).
  const auto rgb = env->render_rgb();
  auto rgb_at = [&](int px, int py) { return rgb.at(4 * px + 2, 4 * py + 2); };
  EXPECT_EQ(rgb_at(7, 14), Bounce::palette().green);
  EXPECT_EQ(rgb_at(17, 14), Bounce::palette().red);
  for (auto [px, py] : {std::pair{7, 14}, {17, 14}, {41, 51}, {62, 78}, {42, 32}, {0, 40}})
    EXPECT_EQ(render::luma(rgb_at(px, py)), at(px, py)) << px << "," << py;
  // Breaking a block updates the cached layer.
  env->set_physical_state(state(40, 50, 0, 0, 60, {{index(0, 1), Bounce::kRed}}));
  env->render_gray(g);
  EXPECT_EQ(at(7, 14), background);
  EXPECT_EQ(at(17, 14), red);
}

// --- determinism, layout, clearing -----------------------------------------------------

std::vector<std::vector<double>> rollout(Bounce& env, std::uint64_t seed, int steps) {
  std::vector<std::vector<double>> out;
  Rng actions(99);
  env.reset(seed);
  for (int t = 0; t < steps; ++t) {
    const auto r = step(env, actions.uniform(-1, 1));
    auto s = env.physical_state();
    s.push_back(r.reward);
    out.push_back(std::move(s));
    if (r.done()) env.reset();
  }
  return out;
}

TEST(Bounce, SeedingIsDeterministic) {
  auto a = make(), b = make();
  const auto ra = rollout(*a, 5, 2500), rb = rollout(*b, 5, 2500);
  EXPECT_EQ(ra, rb);
  const auto rc = rollout(*b, 6, 2500);
  EXPECT_NE(ra.front(), rc.front());
  EXPECT_NE(ra, rc);
}

TEST(Bounce, EachWallHasTheSameNumberOfRedsAtRandomPlaces) {
  auto env = make();
  std::set<std::vector<int>> layouts;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    env->reset(seed);
    EXPECT_EQ(count(*env, Bounce::kRed), 8);  // round(0.25 * 32)
    EXPECT_EQ(count(*env, Bounce::kGreen), 24);
    EXPECT_EQ(env->greens_left(), 24);
    std::vector<int> l;
    for (std::size_t i = 0; i < env->block_count(); ++i) l.push_back(env->block(i));
    layouts.insert(l);
  }
  EXPECT_GE(layouts.size(), 19u);
}

TEST(Bounce, ClearingTheGreensBuildsANewWallAtTheNextPaddleContact) {
  auto env = make();
  env->reset(0);
  env->set_physical_state(
      state(35, 28, 0, -2, 40, {{index(3, 3), Bounce::kGreen}, {index(0, 5), Bounce::kRed}}));
  EXPECT_DOUBLE_EQ(step(*env, 0).reward, 0.5);
  EXPECT_EQ(env->greens_left(), 0);
  // Not yet: the ball is still among the blocks; the red one remains.
  EXPECT_EQ(count(*env, Bounce::kRed), 1);
  EXPECT_EQ(count(*env, Bounce::kGreen), 0);
  const auto walls = env->stats().walls_built;
  // The ball lands on the paddle: a fresh wall.
  env->set_physical_state(std::vector<double>{40, 74, 0, 2, 40});
  const auto r = step(*env, 0);
  EXPECT_DOUBLE_EQ(r.reward, 0.0);
  EXPECT_FALSE(r.done());
  EXPECT_EQ(env->stats().walls_built, walls + 1);
  EXPECT_EQ(count(*env, Bounce::kGreen), 24);
  EXPECT_EQ(count(*env, Bounce::kRed), 8);
  EXPECT_EQ(env->greens_left(), 24);

  // With on_clear=terminate the last green ends the episode (a real termination).
  auto t = make({{"on_clear", "terminate"}});
  t->reset(0);
  t->set_physical_state(state(35, 28, 0, -2, 40, {{index(3, 3), Bounce::kGreen}}));
  const auto rt = step(*t, 0);
  EXPECT_DOUBLE_EQ(rt.reward, 0.5);
  EXPECT_TRUE(rt.terminated);
  EXPECT_FALSE(rt.truncated);
}

TEST(Bounce, ObservationAndTimeLimit) {
  auto env = make({{"state_blocks", "codes"}});
  EXPECT_EQ(env->spec().name, "bounce");
  EXPECT_EQ(env->spec().observation.size(), 5u + kBlocks);
  EXPECT_EQ(env->spec().max_episode_steps, 2000);
  env->reset(0);
  env->set_physical_state(
      state(20, 41, -1, 2, 30, {{index(0, 0), Bounce::kGreen}, {index(0, 1), Bounce::kRed}}));
  std::vector<float> obs(env->spec().observation.size());
  env->observe(obs);
  EXPECT_FLOAT_EQ(obs[0], 0.25f);
  EXPECT_FLOAT_EQ(obs[1], 0.5f);
  EXPECT_FLOAT_EQ(obs[2], -0.5f);
  EXPECT_FLOAT_EQ(obs[3], 1.0f);
  EXPECT_FLOAT_EQ(obs[4], 0.375f);
  EXPECT_FLOAT_EQ(obs[5], 1.0f);
  EXPECT_FLOAT_EQ(obs[6], -1.0f);
  EXPECT_FLOAT_EQ(obs[7], 0.0f);
  EXPECT_TRUE(env->spec().observation.contains(obs));
  env->reset(0);
  StepResult r;
  for (int t = 0; t < 2000; ++t) r = step(*env, 0);
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
}

// env.state_blocks: what the observation says about the wall (the ball and paddle inputs are
// the same in every mode). The wall below: one green and one red block, the other 30 broken.
TEST(Bounce, StateBlocksSettingChoosesTheWallInputs) {
  const auto observe = [](const std::string& mode) {
    auto env = make({{"state_blocks", mode}});
    env->reset(0);
    env->set_physical_state(
        state(20, 41, -1, 2, 30, {{index(0, 0), Bounce::kGreen}, {index(0, 1), Bounce::kRed}}));
    std::vector<float> obs(env->spec().observation.size());
    env->observe(obs);
    EXPECT_TRUE(env->spec().observation.contains(obs)) << mode;
    EXPECT_EQ(env->spec().observation_names.size(), obs.size()) << mode;
    EXPECT_EQ(env->spec().physical_state_names.size(), 5u + kBlocks) << mode;  // unchanged
    EXPECT_FLOAT_EQ(obs[0], 0.25f) << mode;
    EXPECT_FLOAT_EQ(obs[4], 0.375f) << mode;
    return obs;
  };
  EXPECT_EQ(make()->config().state_blocks, "counts");  // the default since 2026-12-18
  EXPECT_EQ(make()->spec().observation.size(), 7u);
  const auto codes = observe("codes");
  ASSERT_EQ(codes.size(), 5u + kBlocks);
  EXPECT_FLOAT_EQ(codes[5], 1.0f);
  EXPECT_FLOAT_EQ(codes[6], -1.0f);
  const auto scaled = observe("scaled");
  ASSERT_EQ(scaled.size(), 5u + kBlocks);
  EXPECT_FLOAT_EQ(scaled[5], 1.0f / 32);
  EXPECT_FLOAT_EQ(scaled[6], -1.0f / 32);
  EXPECT_FLOAT_EQ(scaled[7], 0.0f);
  const auto counts = observe("counts");
  ASSERT_EQ(counts.size(), 7u);
  EXPECT_FLOAT_EQ(counts[5], 1.0f / 32);  // green fraction
  EXPECT_FLOAT_EQ(counts[6], 1.0f / 32);  // red fraction
  EXPECT_EQ(make({{"state_blocks", "counts"}})->spec().observation_names[5], "green_fraction");
  EXPECT_EQ(observe("none").size(), 5u);
  EXPECT_THROW(make({{"state_blocks", "all"}}), Error);
}

TEST(Bounce, PassesTheEnvChecker) {
  auto env = make_env("bounce");
  const auto report = check_env(*env, {.steps = 100'000, .seed = 4, .render_every = 1});
  EXPECT_EQ(report.steps, 100'000);
  EXPECT_EQ(report.episodes, 50);  // truncations only
  EXPECT_EQ(report.terminations, 0);
  EXPECT_LE(report.min_reward, -1.0);  // random play loses balls
  EXPECT_GE(report.max_reward, 0.5);   // and hits green blocks
}

// --- bad input -------------------------------------------------------------------------

TEST(Bounce, BadSettingsAreErrors) {
  EXPECT_NO_THROW(make());
  EXPECT_NO_THROW(make({{"paddle_width", "79"}}));
  EXPECT_THROW(make({{"paddle_widht", "10"}}), Error);  // unknown key
  EXPECT_THROW(make({{"ball_radius", "0"}}), Error);    // out of range
  EXPECT_THROW(make({{"friction", "nan"}}), Error);
  EXPECT_THROW(make({{"on_clear", "explode"}}), Error);
  EXPECT_THROW(make({{"paddle_width", "80"}}), Error);   // as wide as the box
  EXPECT_THROW(make({{"serve_vx_max", "1.0"}}), Error);  // sideways not smaller
  EXPECT_THROW(make({{"serve_vy_min", "2"}}), Error);    // min > max (1.6)
  EXPECT_THROW(make({{"block_rows", "8"}}), Error);      // blocks reach the serve point
  EXPECT_THROW(make({{"paddle_y", "81"}}), Error);       // paddle out of the box
  EXPECT_THROW(make({{"paddle_y", "41"}}), Error);       // paddle above the serve point
  EXPECT_THROW(make({{"block_gap", "4"}}), Error);       // gap swallows the block
  EXPECT_THROW(make({{"red_fraction", "1"}}), Error);    // no green block
  EXPECT_THROW(make({{"ball_radius", "40"}}), Error);    // ball as wide as the box
}

TEST(Bounce, BadPhysicalStatesAreErrors) {
  auto env = make();
  env->reset(0);
  EXPECT_THROW(env->set_physical_state(std::vector<double>{40, 40, 0, 1}), Error);
  EXPECT_THROW(env->set_physical_state(std::vector<double>{40, 40, 0, 1, 40, 1}), Error);
  EXPECT_THROW(env->set_physical_state(state(40, 40, 0, 1, 40, {}, kBlocks - 1)), Error);
  EXPECT_THROW(env->set_physical_state(state(40, 40, 0, 1, 40, {}, kBlocks + 1)), Error);
  const auto before = env->physical_state();
  auto bad = state(40, 40, 0, 1, 40);
  bad[Bounce::kStateHead + 3] = 3;  // not a block code
  EXPECT_THROW(env->set_physical_state(bad), Error);
  bad[Bounce::kStateHead + 3] = 0.5;
  EXPECT_THROW(env->set_physical_state(bad), Error);
  EXPECT_THROW(env->set_physical_state(std::vector<double>{0.5, 40, 0, 1, 40}), Error);
  EXPECT_THROW(env->set_physical_state(std::vector<double>{40, 0.5, 0, 1, 40}), Error);
  EXPECT_THROW(env->set_physical_state(std::vector<double>{40, 83, 0, 1, 40}), Error);
  EXPECT_THROW(env->set_physical_state(std::vector<double>{40, 40, 2.5, 1, 40}), Error);
  EXPECT_THROW(env->set_physical_state(std::vector<double>{40, 40, 0, 1, 5}), Error);
  EXPECT_EQ(env->physical_state(), before);  // rejected states change nothing
  EXPECT_NO_THROW(env->set_physical_state(std::vector<double>{40, 40, 0, 1, 40}));
  EXPECT_NO_THROW(env->set_physical_state(state(40, 40, 0, 1, 40)));
}

// --- scripted controller ---------------------------------------------------------------

TEST(Bounce, ScriptedControllerRarelyLosesTheBall) {
  auto env = make();
  const auto controller = make_bounce_controller(*env);
  std::int64_t lost = 0, greens = 0, reds = 0;
  double total = 0;
  for (std::uint64_t seed = 0; seed < 4; ++seed) {
    env->reset(seed);
    std::vector<double> a(1);
    for (bool done = false; !done;) {
      controller(*env, a);
      const auto r = env->step(a);
      total += r.reward;
      done = r.done();
    }
    lost += env->stats().balls_lost;
    greens += env->stats().greens_hit;
    reds += env->stats().reds_hit;
  }
  // Measured over seeds 0-19: no ball lost, ~34 greens and ~6 reds per 2000-step episode.
  EXPECT_LE(lost, 1);
  EXPECT_GT(greens, 4 * 20);
  EXPECT_LT(reds * 3, greens);  // it aims: reds are 25% of the blocks, far fewer are hit
  EXPECT_GT(total, 4 * 8.0);

  auto pendulum = make_env("pendulum");
  EXPECT_THROW(make_bounce_controller(*pendulum), Error);
}

}  // namespace
}  // namespace cdacn::env
