#pragma once
// Minimal rasteriser for the environments' pictures. Shapes are filled where a pixel's centre
// lies inside them (no anti-aliasing): the agent's 84x84 frames stay crisp, Atari-like, and
// colour frames keep a handful of exact colours, so GIFs need no dithering.
// Coordinates are in pixels, x to the right, y down; everything is clipped to the image.
#include <cstdint>

#include "render/image.hpp"

namespace cdacn::render {

static_assert(sizeof(Rgb) == 3, "Rgb must be packed so an RgbImage can be viewed as Rgb*");

template <class Pixel>
class Canvas {
 public:
  Canvas(Pixel* data, int width, int height) : data_(data), w_(width), h_(height) {}

  int width() const { return w_; }
  int height() const { return h_; }
  void clear(Pixel v);
  void fill_rect(double x0, double y0, double x1, double y1, Pixel v);
  void fill_disc(double cx, double cy, double radius, Pixel v);
  // A segment with round ends ("capsule") of the given half-width.
  void fill_capsule(double x0, double y0, double x1, double y1, double half_width, Pixel v);

 private:
  Pixel* data_;
  int w_, h_;
};

using GrayCanvas = Canvas<std::uint8_t>;
using RgbCanvas = Canvas<Rgb>;

inline RgbCanvas canvas_of(RgbImage& img) {
  return RgbCanvas(reinterpret_cast<Rgb*>(img.data.data()), img.width, img.height);
}
inline GrayCanvas canvas_of(GrayImage& img) {
  return GrayCanvas(img.data.data(), img.width, img.height);
}

extern template class Canvas<std::uint8_t>;
extern template class Canvas<Rgb>;

}  // namespace cdacn::render
