// The pendulum's pictures (docs/env/pendulum.md): the 84x84 gray observation and the colour
// frame for videos, drawn by one code path as Gymnasium's Pendulum-v1 draws its rod.
#include <cmath>

#include "env/pendulum/pendulum.hpp"
#include "render/canvas.hpp"

namespace cdacn::env {

namespace {
// The rod drawn from the pivot at the image centre; theta = 0 points up, positive theta
// turns counter-clockwise as in Gymnasium's rendering.
template <class Pixel>
void draw_pendulum(render::Canvas<Pixel>& c, double theta, Pixel bg, Pixel rod, Pixel pivot) {
  c.clear(bg);
  const double cx = c.width() / 2.0, cy = c.height() / 2.0;
  const double len = 0.42 * c.width();
  const double tx = cx - len * std::sin(theta), ty = cy - len * std::cos(theta);
  c.fill_capsule(cx, cy, tx, ty, 0.05 * c.width(), rod);
  c.fill_disc(cx, cy, 0.025 * c.width(), pivot);
}
}  // namespace

void Pendulum::render_gray(std::span<std::uint8_t> out) const {
  render::GrayCanvas c(out.data(), kPixelSize, kPixelSize);
  draw_pendulum<std::uint8_t>(c, theta_, 0, 200, 90);
}

render::RgbImage Pendulum::render_rgb() const {
  render::RgbImage img(spec().rgb_width, spec().rgb_height);
  auto c = render::canvas_of(img);
  draw_pendulum<render::Rgb>(c, theta_, {255, 255, 255}, {204, 77, 77}, {0, 0, 0});
  return img;
}

}  // namespace cdacn::env
