#pragma once
// Bounce (thesis VIII.B, docs/env/bounce.md): the thesis's Breakout look-alike. A square ball in a
// box with walls left, right and top; it leaves only through the bottom. A paddle at the
// bottom moves by a * paddle_speed per step (a in [-1, 1]) and passes part of its horizontal
// velocity to the ball on contact (friction), which is how the agent aims. Hitting a green
// block gives +0.5, a red one -0.5, and the block breaks (Breakout's rule); losing the ball
// gives -1.0 and re-serves it from the centre. No termination, a time limit truncates.
//
// World units are pixels of the 84x84 observation at the preset sizes (box 80 x 82 inside
// 2-unit walls fills the frame exactly), x to the right, y DOWN (as drawn), time in steps.
// Collisions are exact swept tests of the ball's square against walls, blocks and the paddle's
// top edge (which moves during the step), so nothing tunnels at any speed.
// See docs/env/bounce.md for every constant and the reasons behind the defaults.
// This folder: bounce.cpp the config, spec, rules and collisions; render.cpp the pictures;
// controller.hpp/.cpp the scripted player.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/params.hpp"
#include "env/env.hpp"
#include "env/registry.hpp"

namespace cdacn::env {

class Bounce final : public Env {
 public:
  struct Config {
    // The box: its inside is [0, width] x [0, height]; the walls (drawn only) are outside it.
    double width = 80.0;
    double height = 82.0;
    double wall_thickness = 2.0;
    // The ball is a square of side 2 * ball_radius (Breakout's ball is square).
    double ball_radius = 1.0;
    double ball_speed = 2.0;    // speed after every paddle contact (units per step)
    double serve_vy_min = 1.0;  // serve: vy uniform in [serve_vy_min, serve_vy_max] (down)
    double serve_vy_max = 1.6;
    double serve_vx_max = 0.8;      // and vx uniform in [-serve_vx_max, serve_vx_max]
    double min_vy_fraction = 0.35;  // after a paddle contact |vy| >= this * ball_speed
    // The paddle: its top edge at paddle_y; only that edge collides (a one-way platform).
    double paddle_width = 12.0;
    double paddle_height = 2.0;
    double paddle_y = 76.0;
    double paddle_speed = 3.0;  // units per step for |a| = 1
    double friction = 0.5;      // ball vx += friction * paddle vx on contact
    // The wall of blocks: block_rows x block_cols cells of (width / block_cols) x block_height
    // from y = block_top; each block is its cell inset by block_gap / 2 on every side.
    std::int64_t block_rows = 4;
    std::int64_t block_cols = 8;
    double block_top = 10.0;
    double block_height = 4.0;
    double block_gap = 1.0;
    double red_fraction = 0.25;         // round(red_fraction * blocks) red, placed at random
    std::string on_clear = "new_wall";  // all green gone: "new_wall" | "terminate"
    double reward_green = 0.5;
    double reward_red = -0.5;
    double reward_lost = -1.0;
    std::int64_t max_episode_steps = 2000;
    // What the state observation says about the wall (docs/env/bounce.md, "Observation"):
    // "counts" (the default since 2026-12-18, chosen by measurement: docs/results.md), two
    // inputs, the fractions of the wall's blocks that are green and red; "codes", one input per
    // block (+1 green, -1 red, 0 broken; every run recorded before the setting); "scaled", the
    // same codes divided by the number of blocks; "none", no block input.
    std::string state_blocks = "counts";
    ParamSet params();
  };

  // Block codes, as in physical_state().
  enum Block : std::uint8_t { kBroken = 0, kGreen = 1, kRed = 2 };
  // ball_x, ball_y, ball_vx, ball_vy, paddle_x, then optionally one code per block (the
  // physical state; the observation's block inputs follow Config::state_blocks).
  static constexpr std::size_t kStateHead = 5;

  // Colours of the RGB frame; the gray frame uses their luma().
  struct Palette {
    render::Rgb background, wall, green, red, paddle, ball;
  };
  static Palette palette();

  // Per-episode event counts (diagnostics, not part of the physical state).
  struct Stats {
    std::int64_t greens_hit = 0, reds_hit = 0, balls_lost = 0, paddle_hits = 0, walls_built = 0;
  };

  struct Velocity {
    double vx = 0, vy = 0;
  };
  struct Rect {
    double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  };

  // The spec an instance built from `config` has, without building it (the registry's
  // env_spec: callers that only need sizes do not pay for an instance).
  // Error for settings that are inconsistent together (docs/env/bounce.md).
  static EnvSpec spec_of(Config config);
  // The observation's bounds and names, and the physical state's names, into `s`.
  static void add_state_observation(const Config& c, EnvSpec& s);

  explicit Bounce(const Config& config);

  void observe(std::span<float> out) const override;
  void render_gray(std::span<std::uint8_t> out) const override;
  render::RgbImage render_rgb() const override;
  std::vector<double> physical_state() const override;

  const Config& config() const { return cfg_; }
  const Stats& stats() const { return stats_; }
  double ball_x() const { return x_; }
  double ball_y() const { return y_; }
  double ball_vx() const { return vx_; }
  double ball_vy() const { return vy_; }
  double paddle_x() const { return paddle_x_; }
  std::size_t block_count() const { return blocks_.size(); }
  Block block(std::size_t i) const { return static_cast<Block>(blocks_[i]); }
  Block block(std::int64_t row, std::int64_t col) const {
    return block(static_cast<std::size_t>(row * cfg_.block_cols + col));
  }
  // Block i's rectangle (what is drawn and what the ball collides with).
  const Rect& block_rect(std::size_t i) const { return rects_[i]; }
  std::int64_t greens_left() const { return greens_left_; }
  // Largest |vx| or |vy| the ball can have (the observation's velocity scale).
  double max_speed() const { return max_speed_; }

  // The paddle's centre after moving by a * paddle_speed, stopped by the walls.
  static double move_paddle(double paddle_x, double a, const Config& c);
  // The ball's velocity after a contact with the paddle's top moving at paddle_vx: reflect
  // up, add friction * paddle_vx sideways, rescale to ball_speed, keep |vy| >= the minimum.
  static Velocity paddle_bounce(Velocity in, double paddle_vx, const Config& c);

 protected:
  void reset_impl() override;
  Outcome step_impl(std::span<const double> action) override;
  void set_physical_state_impl(std::span<const double> s) override;
  bool accepts_state_length(std::size_t n) const override {
    return n == kStateHead || n == kStateHead + blocks_.size();
  }

 private:
  enum class Kind { kNone, kWallSide, kWallTop, kPaddle, kBlock, kLost };
  struct Contact {
    double t;  // time of the contact from now, in steps
    Kind kind;
    int axis;  // for blocks: 0 the ball hits a side (vx flips), 1 top/bottom (vy flips)
    std::size_t block;
  };

  Contact next_contact(double horizon, double paddle_now, double paddle_vx) const;
  void consider_blocks(double horizon, Contact& best) const;
  void hit_block(std::size_t i, int axis, Outcome& out);
  void serve();
  void new_wall();
  void maybe_new_wall();

  Config cfg_;
  bool terminate_on_clear_ = false;
  double max_speed_ = 0;
  double cell_width_ = 0;
  std::int64_t n_red_ = 0;
  std::vector<Rect> rects_;  // each block's rectangle (row-major from the top left)
  Rect band_{};              // the rectangle around all blocks
  std::vector<std::uint8_t> blocks_;
  std::vector<std::uint32_t> order_;  // scratch for the random layout (no allocation later)
  std::int64_t greens_left_ = 0;
  double x_ = 0, y_ = 0, vx_ = 0, vy_ = 0, paddle_x_ = 0;
  Stats stats_;

  // The 84x84 frame's walls and blocks, redrawn only when a block changes.
  mutable std::array<std::uint8_t, kPixelCount> static_gray_{};
  mutable bool static_dirty_ = true;
};

std::unique_ptr<Env> make_bounce(const Overrides& overrides);

}  // namespace cdacn::env
