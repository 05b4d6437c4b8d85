// Bounce's pictures: the 84x84 gray observation (cached walls + blocks, then paddle and
// ball) and the 336x336 colour frame for videos. Both come from one drawing code path; the
// gray levels are the luma() of the colours, so what a person sees is what the agent sees.
#include <algorithm>
#include <cstring>

#include "env/bounce/bounce.hpp"
#include "render/canvas.hpp"

namespace cdacn::env {

Bounce::Palette Bounce::palette() {
  // Chosen for their BT.601 luma, which the agent sees: 0, 68, 112, 154, 212, 255, at
  // least 40 levels apart pairwise, red darker than the wall and green brighter.
  return {
      .background = {0, 0, 0},    // luma 0
      .wall = {112, 112, 112},    // luma 112
      .green = {60, 220, 60},     // luma 154
      .red = {180, 20, 20},       // luma 68
      .paddle = {210, 210, 230},  // luma 212
      .ball = {255, 255, 255},    // luma 255
  };
}

namespace {

template <class Pixel>
struct Levels {
  Pixel background, wall, green, red, paddle, ball;
};

Levels<render::Rgb> rgb_levels() {
  const auto p = Bounce::palette();
  return {p.background, p.wall, p.green, p.red, p.paddle, p.ball};
}

Levels<std::uint8_t> gray_levels() {
  const auto p = Bounce::palette();
  return {render::luma(p.background), render::luma(p.wall),   render::luma(p.green),
          render::luma(p.red),        render::luma(p.paddle), render::luma(p.ball)};
}

// World -> pixels: the box with its walls, [-wall, width + wall] x [-wall, height], scaled
// uniformly to fit the image and centred. At the preset sizes (84 x 84 units) the 84x84
// frame is exactly 1 px per unit, so the ball is always exactly 2x2 pixels.
struct View {
  double scale, ox, oy;
  double px(double x) const { return ox + scale * x; }
  double py(double y) const { return oy + scale * y; }
};

View view_of(const Bounce::Config& c, int w, int h) {
  const double ww = c.width + 2 * c.wall_thickness, wh = c.height + c.wall_thickness;
  const double s = std::min(w / ww, h / wh);
  return {s, (w - s * ww) / 2 + s * c.wall_thickness, (h - s * wh) / 2 + s * c.wall_thickness};
}

template <class Pixel>
void fill(render::Canvas<Pixel>& canvas, const View& v, double x0, double y0, double x1, double y1,
          Pixel p) {
  canvas.fill_rect(v.px(x0), v.py(y0), v.px(x1), v.py(y1), p);
}

template <class Pixel>
void draw_static(const Bounce& b, render::Canvas<Pixel>& canvas, const View& v,
                 const Levels<Pixel>& l) {
  const auto& c = b.config();
  const double t = c.wall_thickness;
  canvas.clear(l.background);
  fill(canvas, v, -t, -t, 0.0, c.height, l.wall);               // left
  fill(canvas, v, c.width, -t, c.width + t, c.height, l.wall);  // right
  fill(canvas, v, -t, -t, c.width + t, 0.0, l.wall);            // top
  for (std::size_t i = 0; i < b.block_count(); ++i) {
    if (b.block(i) == Bounce::kBroken) continue;
    const auto& r = b.block_rect(i);
    fill(canvas, v, r.x0, r.y0, r.x1, r.y1, b.block(i) == Bounce::kGreen ? l.green : l.red);
  }
}

template <class Pixel>
void draw_moving(const Bounce& b, render::Canvas<Pixel>& canvas, const View& v,
                 const Levels<Pixel>& l) {
  const auto& c = b.config();
  const double half = c.paddle_width / 2, r = c.ball_radius;
  fill(canvas, v, b.paddle_x() - half, c.paddle_y, b.paddle_x() + half,
       c.paddle_y + c.paddle_height, l.paddle);
  fill(canvas, v, b.ball_x() - r, b.ball_y() - r, b.ball_x() + r, b.ball_y() + r, l.ball);
}

}  // namespace

void Bounce::render_gray(std::span<std::uint8_t> out) const {
  static const Levels<std::uint8_t> levels = gray_levels();
  static_assert(sizeof(static_gray_) == kPixelCount);
  const View v = view_of(cfg_, kPixelSize, kPixelSize);
  if (static_dirty_) {
    render::GrayCanvas layer(static_gray_.data(), kPixelSize, kPixelSize);
    draw_static<std::uint8_t>(*this, layer, v, levels);
    static_dirty_ = false;
  }
  std::memcpy(out.data(), static_gray_.data(), kPixelCount);
  render::GrayCanvas canvas(out.data(), kPixelSize, kPixelSize);
  draw_moving<std::uint8_t>(*this, canvas, v, levels);
}

render::RgbImage Bounce::render_rgb() const {
  render::RgbImage img(spec().rgb_width, spec().rgb_height);
  auto canvas = render::canvas_of(img);
  const View v = view_of(cfg_, img.width, img.height);
  const auto levels = rgb_levels();
  draw_static<render::Rgb>(*this, canvas, v, levels);
  draw_moving<render::Rgb>(*this, canvas, v, levels);
  return img;
}

}  // namespace cdacn::env
