#include "render/canvas.hpp"

#include <algorithm>
#include <cmath>

namespace cdacn::render {

namespace {
// Pixel (i) has its centre at i + 0.5: the pixels whose centres lie in [a, b) are
// ceil(a - 0.5) .. ceil(b - 0.5) - 1.
int first_pixel(double a) { return static_cast<int>(std::ceil(a - 0.5)); }
}  // namespace

template <class Pixel>
void Canvas<Pixel>::clear(Pixel v) {
  std::fill(data_, data_ + static_cast<std::ptrdiff_t>(w_) * h_, v);
}

template <class Pixel>
void Canvas<Pixel>::fill_rect(double x0, double y0, double x1, double y1, Pixel v) {
  const int ix0 = std::max(0, first_pixel(std::min(x0, x1)));
  const int ix1 = std::min(w_, first_pixel(std::max(x0, x1)));
  const int iy0 = std::max(0, first_pixel(std::min(y0, y1)));
  const int iy1 = std::min(h_, first_pixel(std::max(y0, y1)));
  for (int y = iy0; y < iy1; ++y) std::fill(data_ + y * w_ + ix0, data_ + y * w_ + ix1, v);
}

template <class Pixel>
void Canvas<Pixel>::fill_disc(double cx, double cy, double radius, Pixel v) {
  fill_capsule(cx, cy, cx, cy, radius, v);
}

template <class Pixel>
void Canvas<Pixel>::fill_capsule(double x0, double y0, double x1, double y1, double r, Pixel v) {
  const int ix0 = std::max(0, first_pixel(std::min(x0, x1) - r));
  const int ix1 = std::min(w_, first_pixel(std::max(x0, x1) + r));
  const int iy0 = std::max(0, first_pixel(std::min(y0, y1) - r));
  const int iy1 = std::min(h_, first_pixel(std::max(y0, y1) + r));
  const double dx = x1 - x0, dy = y1 - y0;
  const double len2 = dx * dx + dy * dy;
  const double r2 = r * r;
  for (int y = iy0; y < iy1; ++y) {
    const double py = y + 0.5;
    for (int x = ix0; x < ix1; ++x) {
      const double px = x + 0.5;
      // Distance from the pixel centre to the segment.
      double t = len2 > 0 ? ((px - x0) * dx + (py - y0) * dy) / len2 : 0.0;
      t = std::clamp(t, 0.0, 1.0);
      const double ex = px - (x0 + t * dx), ey = py - (y0 + t * dy);
      if (ex * ex + ey * ey <= r2) data_[y * w_ + x] = v;
    }
  }
}

template class Canvas<std::uint8_t>;
template class Canvas<Rgb>;

}  // namespace cdacn::render
