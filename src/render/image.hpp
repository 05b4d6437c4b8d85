#pragma once
// Plain image buffers. Gray is one byte per pixel; Rgb is three (r, g, b), row-major.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace cdacn::render {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};

// ITU-R BT.601 luma: the grayscale level a colour becomes in the agent's observation.
inline std::uint8_t luma(Rgb c) {
  return static_cast<std::uint8_t>((299 * c.r + 587 * c.g + 114 * c.b + 500) / 1000);
}

struct RgbImage {
  int width = 0, height = 0;
  std::vector<std::uint8_t> data;  // width * height * 3
  RgbImage() = default;
  RgbImage(int w, int h) : width(w), height(h), data(static_cast<std::size_t>(w) * h * 3, 0) {}
  Rgb at(int x, int y) const {
    const auto* p = &data[(static_cast<std::size_t>(y) * width + x) * 3];
    return {p[0], p[1], p[2]};
  }
};

struct GrayImage {
  int width = 0, height = 0;
  std::vector<std::uint8_t> data;  // width * height
  GrayImage() = default;
  GrayImage(int w, int h) : width(w), height(h), data(static_cast<std::size_t>(w) * h, 0) {}
};

}  // namespace cdacn::render
