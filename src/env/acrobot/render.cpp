// The acrobot's pictures (docs/env/acrobot.md, thesis Figure 6a): the 84x84 gray observation
// and the colour frame for videos, drawn by one code path so both show the same geometry.
#include <cmath>

#include "env/acrobot/acrobot.hpp"
#include "render/canvas.hpp"

namespace cdacn::env {

namespace {

template <class Pixel>
struct Look {
  Pixel background, link, joint, pivot;
  double half_width, joint_radius, pivot_radius;  // fractions of the image width
  bool goal_line = false;  // a thin line at height l1 (Gymnasium's goal height)
  Pixel goal{};
};

// Pivot at the image centre, y up on screen; scaled so that l1 + l2 reaches 46% of the
// width from the centre (the fully stretched acrobot fits with a small margin).
template <class Pixel>
void draw_acrobot(render::Canvas<Pixel>& c, const Acrobot::Config& cfg, const Acrobot::State& s,
                  const Look<Pixel>& look) {
  c.clear(look.background);
  const double w = c.width();
  const double cx = w / 2.0, cy = c.height() / 2.0;
  const double scale = 0.46 * w / (cfg.l1 + cfg.l2);
  const double t12 = s.theta1 + s.theta2;
  const double x1 = cx + scale * cfg.l1 * std::sin(s.theta1);
  const double y1 = cy + scale * cfg.l1 * std::cos(s.theta1);
  const double x2 = x1 + scale * cfg.l2 * std::sin(t12);
  const double y2 = y1 + scale * cfg.l2 * std::cos(t12);
  if (look.goal_line) {
    const double gy = cy - scale * cfg.l1;
    c.fill_rect(0, gy - 0.75, w, gy + 0.75, look.goal);
  }
  c.fill_capsule(cx, cy, x1, y1, look.half_width * w, look.link);
  c.fill_capsule(x1, y1, x2, y2, look.half_width * w, look.link);
  if (look.pivot_radius > 0) c.fill_disc(cx, cy, look.pivot_radius * w, look.pivot);
  c.fill_disc(x1, y1, look.joint_radius * w, look.joint);
}

}  // namespace

// Links 200, the actuated joint 100 on black: the joint's level appears nowhere else, so the
// agent can tell which end of link 1 is the elbow. The pivot is always at the centre and
// carries no information, so it is not drawn.
void Acrobot::render_gray(std::span<std::uint8_t> out) const {
  render::GrayCanvas c(out.data(), kPixelSize, kPixelSize);
  draw_acrobot<std::uint8_t>(c, cfg_, s_, {0, 200, 100, 0, 0.03, 0.045, 0.0});
}

// Figure 6a: two dark links on white, the actuated joint a red vertex. For the Gymnasium
// task a thin line marks the height the tip must pass.
render::RgbImage Acrobot::render_rgb() const {
  render::RgbImage img(spec().rgb_width, spec().rgb_height);
  auto c = render::canvas_of(img);
  const Look<render::Rgb> look{{255, 255, 255}, {40, 40, 48}, {220, 30, 30}, {130, 130, 130}, 0.02,
                               0.035,           0.02,         gym_reward_,   {170, 170, 170}};
  draw_acrobot<render::Rgb>(c, cfg_, s_, look);
  return img;
}

}  // namespace cdacn::env
