#include "env/bounce/bounce.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "core/error.hpp"

namespace cdacn::env {

ParamSet Bounce::Config::params() {
  ParamSet p("bounce");
  p.real("width", width, 4.0, 1000.0, "inside width of the box (units; 1 unit = 1 px at 84x84)")
      .real("height", height, 4.0, 1000.0, "inside height of the box, top wall to bottom edge")
      .real("wall_thickness", wall_thickness, 0.0, 100.0, "drawn thickness of the three walls")
      .real("ball_radius", ball_radius, 0.1, 50.0, "half the side of the square ball")
      .real("ball_speed", ball_speed, 0.01, 100.0, "ball speed after a paddle contact (units/step)")
      .real("serve_vy_min", serve_vy_min, 0.01, 100.0, "serve: smallest downward speed")
      .real("serve_vy_max", serve_vy_max, 0.01, 100.0, "serve: largest downward speed")
      .real("serve_vx_max", serve_vx_max, 0.0, 100.0,
            "serve: sideways speed uniform in [-this, this], must be < serve_vy_min")
      .real("min_vy_fraction", min_vy_fraction, 0.05, 0.95,
            "after a paddle contact |vy| >= this * ball_speed (never flat)")
      .real("paddle_width", paddle_width, 0.1, 1000.0, "paddle width (units)")
      .real("paddle_height", paddle_height, 0.1, 100.0, "paddle height (units, drawn)")
      .real("paddle_y", paddle_y, 0.0, 1000.0, "y of the paddle's top edge (y grows downward)")
      .real("paddle_speed", paddle_speed, 0.0, 100.0, "paddle move per step for |a| = 1")
      .real("friction", friction, 0.0, 10.0,
            "on contact the ball's vx gains friction * the paddle's vx")
      .integer("block_rows", block_rows, 1, 32, "rows of blocks")
      .integer("block_cols", block_cols, 1, 64, "columns of blocks (each width / block_cols wide)")
      .real("block_top", block_top, 0.0, 1000.0, "y of the top of the first row of cells")
      .real("block_height", block_height, 0.1, 100.0, "height of a row of cells")
      .real("block_gap", block_gap, 0.0, 100.0, "gap between neighbouring blocks")
      .real("red_fraction", red_fraction, 0.0, 1.0,
            "round(red_fraction * blocks) of each wall are red, at random places")
      .choice("on_clear", on_clear, {"new_wall", "terminate"},
              "when the last green block breaks: a new wall at the next paddle contact or "
              "serve, or terminate the episode")
      .real("reward_green", reward_green, -100.0, 100.0, "reward for hitting a green block")
      .real("reward_red", reward_red, -100.0, 100.0, "reward for hitting a red block")
      .real("reward_lost", reward_lost, -100.0, 100.0, "reward for losing the ball")
      .integer("max_episode_steps", max_episode_steps, 1, 1'000'000'000, "time limit (steps)")
      .choice("state_blocks", state_blocks, {"counts", "codes", "scaled", "none"},
              "the wall in the state observation: the green and red fractions, a code per "
              "block (+1 green, -1 red, 0 broken), the codes / blocks, or nothing")
      .legacy("codes");
  return p;
}

namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw Error("bounce: inconsistent settings: " + what);
}

std::string num(double v) {
  std::string s = std::to_string(v);
  s.erase(s.find_last_not_of('0') + 1);
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

// The settings each make sense alone (ParamSet checks ranges); these are the relations
// between them without which the game is broken.
void validate(const Bounce::Config& c) {
  const double r = c.ball_radius;
  require(2 * r < c.width, "the ball (2 * ball_radius = " + num(2 * r) +
                               ") must be narrower than the box (width " + num(c.width) + ")");
  require(c.paddle_width < c.width, "the paddle (paddle_width " + num(c.paddle_width) +
                                        ") must be narrower than the box (width " + num(c.width) +
                                        ")");
  require(c.paddle_y + c.paddle_height <= c.height,
          "the paddle (paddle_y + paddle_height = " + num(c.paddle_y + c.paddle_height) +
              ") must lie inside the box (height " + num(c.height) + ")");
  require(c.paddle_y >= c.height / 2 + r,
          "the paddle's top (paddle_y " + num(c.paddle_y) +
              ") must be below the serve point (height / 2 + ball_radius = " +
              num(c.height / 2 + r) + ")");
  const double band_bottom = c.block_top + static_cast<double>(c.block_rows) * c.block_height;
  require(band_bottom + r <= c.height / 2,
          "the blocks (down to block_top + block_rows * block_height = " + num(band_bottom) +
              ") must end above the serve point (height / 2 - ball_radius = " +
              num(c.height / 2 - r) + ")");
  const double cell_w = c.width / static_cast<double>(c.block_cols);
  require(c.block_gap < cell_w && c.block_gap < c.block_height,
          "block_gap " + num(c.block_gap) + " must be smaller than a cell (" + num(cell_w) + " x " +
              num(c.block_height) + ")");
  require(c.serve_vy_min <= c.serve_vy_max,
          "serve_vy_min " + num(c.serve_vy_min) + " exceeds serve_vy_max " + num(c.serve_vy_max));
  require(c.serve_vx_max < c.serve_vy_min,
          "the serve's sideways speed (serve_vx_max " + num(c.serve_vx_max) +
              ") must be smaller than its downward speed (serve_vy_min " + num(c.serve_vy_min) +
              ")");
  const auto n = c.block_rows * c.block_cols;
  const auto n_red = static_cast<std::int64_t>(std::llround(c.red_fraction * n));
  require(n_red < n, "red_fraction " + num(c.red_fraction) + " leaves no green block");
}

}  // namespace

EnvSpec Bounce::spec_of(Config c) {
  validate(c);
  EnvSpec s;
  s.name = "bounce";
  add_state_observation(c, s);  // state_observation.cpp
  s.action_dim = 1;
  s.max_episode_steps = c.max_episode_steps;
  s.rgb_width = s.rgb_height = 336;
  s.config = c.params().to_json();
  return s;
}

Bounce::Bounce(const Config& config) : Env(spec_of(config)), cfg_(config) {
  terminate_on_clear_ = cfg_.on_clear == "terminate";
  max_speed_ = std::max(cfg_.ball_speed, std::hypot(cfg_.serve_vx_max, cfg_.serve_vy_max));
  cell_width_ = cfg_.width / static_cast<double>(cfg_.block_cols);
  const auto n = static_cast<std::size_t>(cfg_.block_rows * cfg_.block_cols);
  n_red_ = static_cast<std::int64_t>(std::llround(cfg_.red_fraction * static_cast<double>(n)));
  const double h = cfg_.block_gap / 2;
  rects_.reserve(n);
  for (std::int64_t row = 0; row < cfg_.block_rows; ++row)
    for (std::int64_t col = 0; col < cfg_.block_cols; ++col) {
      const double x = static_cast<double>(col) * cell_width_;
      const double y = cfg_.block_top + static_cast<double>(row) * cfg_.block_height;
      rects_.push_back({x + h, y + h, x + cell_width_ - h, y + cfg_.block_height - h});
    }
  band_ = {rects_.front().x0, rects_.front().y0, rects_.back().x1, rects_.back().y1};
  blocks_.assign(n, kGreen);
  greens_left_ = static_cast<std::int64_t>(n);
  order_.resize(n);
  x_ = cfg_.width / 2;
  y_ = cfg_.height / 2;
  paddle_x_ = cfg_.width / 2;
}

// ---------------------------------------------------------------------------------------
// The rules.

double Bounce::move_paddle(double paddle_x, double a, const Config& c) {
  const double half = c.paddle_width / 2;
  return std::clamp(paddle_x + a * c.paddle_speed, half, c.width - half);
}

Bounce::Velocity Bounce::paddle_bounce(Velocity in, double paddle_vx, const Config& c) {
  double vx = in.vx + c.friction * paddle_vx;
  double vy = -std::abs(in.vy);
  const double speed = c.ball_speed;
  const double norm = std::hypot(vx, vy);
  if (norm > 0) {
    vx *= speed / norm;
    vy *= speed / norm;
  } else {
    vy = -speed;
  }
  // Never (nearly) flat: a horizontal ball would bounce between the side walls for ever.
  const double min_vy = c.min_vy_fraction * speed;
  if (-vy < min_vy) {
    vy = -min_vy;
    vx = std::copysign(std::sqrt(speed * speed - min_vy * min_vy), vx);
  }
  return {vx, vy};
}

void Bounce::serve() {
  x_ = cfg_.width / 2;
  y_ = cfg_.height / 2;
  vy_ = rng().uniform(cfg_.serve_vy_min, cfg_.serve_vy_max);
  vx_ = rng().uniform(-cfg_.serve_vx_max, cfg_.serve_vx_max);
}

void Bounce::new_wall() {
  // Exactly n_red_ red blocks at uniformly random places (a partial Fisher-Yates shuffle),
  // so every wall is worth the same and the agent has to aim, not memorise.
  std::iota(order_.begin(), order_.end(), 0u);
  std::fill(blocks_.begin(), blocks_.end(), kGreen);
  const auto n = order_.size();
  for (std::size_t i = 0; i < static_cast<std::size_t>(n_red_); ++i) {
    const auto j = i + static_cast<std::size_t>(rng().below(n - i));
    std::swap(order_[i], order_[j]);
    blocks_[order_[i]] = kRed;
  }
  greens_left_ = static_cast<std::int64_t>(n) - n_red_;
  ++stats_.walls_built;
  static_dirty_ = true;
}

// A cleared wall is replaced only when the ball is far below the blocks (at a paddle contact
// or a serve), so a new block never appears on top of the ball.
void Bounce::maybe_new_wall() {
  if (greens_left_ == 0 && !terminate_on_clear_) new_wall();
}

void Bounce::reset_impl() {
  stats_ = {};
  paddle_x_ = cfg_.width / 2;
  new_wall();
  serve();
}

// ---------------------------------------------------------------------------------------
// Swept collision. The ball's centre moves on a straight line between contacts; a contact
// with a rectangle is the centre entering the rectangle grown by the ball's half side (the
// Minkowski sum of two axis-aligned squares/rectangles), which is exact for a square ball.

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// A step ends after at most this many contacts (a ball squeezed into a corner); the rest of
// that step's motion is dropped, which only matters in contrived states.
constexpr int kMaxContacts = 16;

struct SweepHit {
  double t = kInf;
  int axis = 0;  // 0: entered through a vertical side (x flips), 1: through top/bottom
};

// Earliest t in [0, horizon] at which a point at (x, y) moving at (vx, vy) enters the open
// rectangle (x0, x1) x (y0, y1) (slab method). A point already inside, or on the boundary
// moving out or along it, never hits: after a reflection the ball touches the face it left.
SweepHit sweep_rect(double x, double y, double vx, double vy, double x0, double y0, double x1,
                    double y1, double horizon) {
  double tx0 = -kInf, tx1 = kInf, ty0 = -kInf, ty1 = kInf;
  if (vx != 0) {
    const double a = (x0 - x) / vx, b = (x1 - x) / vx;
    tx0 = std::min(a, b);
    tx1 = std::max(a, b);
  } else if (!(x > x0 && x < x1)) {
    return {};
  }
  if (vy != 0) {
    const double a = (y0 - y) / vy, b = (y1 - y) / vy;
    ty0 = std::min(a, b);
    ty1 = std::max(a, b);
  } else if (!(y > y0 && y < y1)) {
    return {};
  }
  const double enter = std::max(tx0, ty0), exit = std::min(tx1, ty1);
  if (enter < 0 || enter > horizon || enter >= exit) return {};
  return {enter, tx0 > ty0 ? 0 : 1};  // a tie (a corner) reflects vertically
}

// Time for a coordinate at p moving at v to reach `wall`, or 0 if it is already past it.
double time_to(double p, double v, double wall) { return std::max(0.0, (wall - p) / v); }

}  // namespace

Bounce::Contact Bounce::next_contact(double horizon, double paddle_now, double paddle_vx) const {
  const double r = cfg_.ball_radius;
  Contact best{kInf, Kind::kNone, 0, 0};
  auto consider = [&](double t, Kind kind) {
    if (t <= horizon && t < best.t) best = {t, kind, 0, 0};
  };
  if (vx_ < 0) consider(time_to(x_, vx_, r), Kind::kWallSide);
  if (vx_ > 0) consider(time_to(x_, vx_, cfg_.width - r), Kind::kWallSide);
  if (vy_ < 0) consider(time_to(y_, vy_, r), Kind::kWallTop);
  if (vy_ > 0) {
    // The paddle's top edge, moving sideways at paddle_vx during the step: the ball lands if
    // it is over the paddle (relative offset within half widths) when it reaches that edge.
    const double top = cfg_.paddle_y - r;
    if (y_ <= top + 1e-9) {
      const double t = time_to(y_, vy_, top);
      const double offset = (x_ + vx_ * t) - (paddle_now + paddle_vx * t);
      if (std::abs(offset) <= cfg_.paddle_width / 2 + r) consider(t, Kind::kPaddle);
    }
    consider(time_to(y_, vy_, cfg_.height + r), Kind::kLost);
  }
  consider_blocks(horizon, best);
  return best;
}

void Bounce::consider_blocks(double horizon, Contact& best) const {
  const double r = cfg_.ball_radius;
  const double h = std::min(horizon, best.t);  // nothing later than the best so far matters
  const double ex = x_ + vx_ * h, ey = y_ + vy_ * h;
  const double lo_x = std::min(x_, ex) - r, hi_x = std::max(x_, ex) + r;
  const double lo_y = std::min(y_, ey) - r, hi_y = std::max(y_, ey) + r;
  // Broad phase: only the cells the swept square's bounding box touches.
  if (hi_y <= band_.y0 || lo_y >= band_.y1 || hi_x <= band_.x0 || lo_x >= band_.x1) return;
  const auto rows = cfg_.block_rows, cols = cfg_.block_cols;
  auto cell = [](double v, double origin, double size, std::int64_t n) {
    return std::clamp(static_cast<std::int64_t>(std::floor((v - origin) / size)), std::int64_t{0},
                      n - 1);
  };
  const auto r0 = cell(lo_y, cfg_.block_top, cfg_.block_height, rows);
  const auto r1 = cell(hi_y, cfg_.block_top, cfg_.block_height, rows);
  const auto c0 = cell(lo_x, 0.0, cell_width_, cols);
  const auto c1 = cell(hi_x, 0.0, cell_width_, cols);
  for (auto row = r0; row <= r1; ++row)
    for (auto col = c0; col <= c1; ++col) {
      const auto i = static_cast<std::size_t>(row * cols + col);
      if (blocks_[i] == kBroken) continue;
      const Rect& b = rects_[i];
      const SweepHit hit =
          sweep_rect(x_, y_, vx_, vy_, b.x0 - r, b.y0 - r, b.x1 + r, b.y1 + r, horizon);
      if (hit.t < best.t) best = {hit.t, Kind::kBlock, hit.axis, i};
    }
}

void Bounce::hit_block(std::size_t i, int axis, Outcome& out) {
  if (axis == 0)
    vx_ = -vx_;
  else
    vy_ = -vy_;
  if (blocks_[i] == kGreen) {
    out.reward += cfg_.reward_green;
    ++stats_.greens_hit;
    --greens_left_;
    if (greens_left_ == 0 && terminate_on_clear_) out.terminated = true;
  } else {
    out.reward += cfg_.reward_red;
    ++stats_.reds_hit;
  }
  blocks_[i] = kBroken;
  static_dirty_ = true;
}

Env::Outcome Bounce::step_impl(std::span<const double> action) {
  const double paddle_start = paddle_x_;
  paddle_x_ = move_paddle(paddle_x_, action[0], cfg_);
  const double paddle_vx = paddle_x_ - paddle_start;  // constant over the step
  Outcome out;
  double t = 0;  // time already simulated in this step
  for (int n = 0; n < kMaxContacts && t < 1.0; ++n) {
    const double horizon = 1.0 - t;
    const Contact c = next_contact(horizon, paddle_start + paddle_vx * t, paddle_vx);
    const double dt = c.kind == Kind::kNone ? horizon : c.t;
    x_ += vx_ * dt;
    y_ += vy_ * dt;
    t += dt;
    switch (c.kind) {
      case Kind::kNone: break;
      case Kind::kWallSide: vx_ = -vx_; break;
      case Kind::kWallTop: vy_ = -vy_; break;
      case Kind::kPaddle: {
        const Velocity v = paddle_bounce({vx_, vy_}, paddle_vx, cfg_);
        vx_ = v.vx;
        vy_ = v.vy;
        ++stats_.paddle_hits;
        maybe_new_wall();
        break;
      }
      case Kind::kBlock: hit_block(c.block, c.axis, out); break;
      case Kind::kLost:
        out.reward += cfg_.reward_lost;
        ++stats_.balls_lost;
        maybe_new_wall();
        serve();  // the new ball starts moving in the next step
        return out;
    }
    if (c.kind == Kind::kNone || out.terminated) break;
  }
  // Contacts put the ball exactly on a wall; clamp away the rounding so it never pokes out.
  const double r = cfg_.ball_radius;
  x_ = std::clamp(x_, r, cfg_.width - r);
  y_ = std::max(y_, r);
  return out;
}

// ---------------------------------------------------------------------------------------
// State and observation.

std::vector<double> Bounce::physical_state() const {
  std::vector<double> s = {x_, y_, vx_, vy_, paddle_x_};
  for (auto b : blocks_) s.push_back(b);
  return s;
}

void Bounce::set_physical_state_impl(std::span<const double> s) {
  const double r = cfg_.ball_radius;
  auto check = [](bool ok, const std::string& what) {
    if (!ok) throw Error("bounce: physical state: " + what);
  };
  // Everything is checked before anything changes, so a rejected state leaves the env as is.
  check(s[0] >= r && s[0] <= cfg_.width - r,
        "ball_x " + num(s[0]) + " outside [" + num(r) + ", " + num(cfg_.width - r) + "]");
  check(s[1] >= r && s[1] < cfg_.height + r,
        "ball_y " + num(s[1]) + " outside [" + num(r) + ", " + num(cfg_.height + r) + ")");
  check(std::abs(s[2]) <= max_speed_ && std::abs(s[3]) <= max_speed_,
        "ball velocity (" + num(s[2]) + ", " + num(s[3]) + ") exceeds max speed " +
            num(max_speed_) + " per component");
  const double half = cfg_.paddle_width / 2;
  check(s[4] >= half && s[4] <= cfg_.width - half,
        "paddle_x " + num(s[4]) + " outside [" + num(half) + ", " + num(cfg_.width - half) + "]");
  for (std::size_t i = kStateHead; i < s.size(); ++i)
    check(s[i] == 0.0 || s[i] == 1.0 || s[i] == 2.0,  // kBroken, kGreen, kRed
          "block_" + std::to_string(i - kStateHead) + " = " + num(s[i]) +
              " is not 0 (broken), 1 (green) or 2 (red)");
  x_ = s[0];
  y_ = s[1];
  vx_ = s[2];
  vy_ = s[3];
  paddle_x_ = s[4];
  if (s.size() > kStateHead) {
    greens_left_ = 0;
    for (std::size_t i = 0; i < blocks_.size(); ++i) {
      blocks_[i] = static_cast<std::uint8_t>(s[kStateHead + i]);
      greens_left_ += blocks_[i] == kGreen;
    }
    static_dirty_ = true;
  }
}

std::unique_ptr<Env> make_bounce(const Overrides& overrides) {
  return build_env<Bounce>(Bounce::Config{}, overrides);
}

}  // namespace cdacn::env
