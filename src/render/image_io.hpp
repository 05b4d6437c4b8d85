#pragma once
// Writing pictures: PNG (libpng) for single frames, animated GIF (giflib) for episodes, both
// through the atomic writer (core/atomic_file.hpp: a complete file or none, and nothing but a
// regular file is replaced). Every failure (unwritable path, wrong frame size) throws
// cdacn::Error naming the file.
#include <memory>
#include <string>

#include "render/image.hpp"

namespace cdacn::render {

void write_png(const std::string& path, const RgbImage& image);
void write_png(const std::string& path, const GrayImage& image);
// Any 8-bit PNG, converted to RGB (a gray file reads back as r = g = b). For tests and tools;
// Error naming the path if the file is missing or not a PNG.
RgbImage read_png(const std::string& path);

// Animated GIF, looping forever. Frames must all have the size given at construction. Colours
// are mapped exactly when the frame has at most 256 of them (our renders do), else to a fixed
// 6x7x6 colour cube. Only the rectangle that changed since the previous frame is stored (the
// rest is left in place), which keeps episode GIFs small; a decoder sees the full frames.
// The file is written to "<path>.tmp" and renamed on close() (core/atomic_file.hpp), so a
// failed or interrupted write never leaves a half-written GIF under the final name.
class GifWriter {
 public:
  GifWriter(std::string path, int width, int height, int delay_centiseconds);
  // Without close(), the write is abandoned: the temporary file is removed and nothing
  // appears under the final name (so an exception mid-episode leaves no partial video).
  ~GifWriter();
  GifWriter(const GifWriter&) = delete;
  GifWriter& operator=(const GifWriter&) = delete;
  void add_frame(const RgbImage& frame);
  // Finishes the file and renames it into place. Error if no frame was added.
  void close();
  int frames() const { return frames_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int frames_ = 0;
};

}  // namespace cdacn::render
