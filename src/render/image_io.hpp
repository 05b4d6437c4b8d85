#pragma once
// Writing pictures: PNG (libpng) for single frames, animated GIF (giflib) for episodes.
// Every failure (unwritable path, wrong frame size) throws cdacn::Error naming the file.
#include <memory>
#include <string>

#include "render/image.hpp"

namespace cdacn::render {

void write_png(const std::string& path, const RgbImage& image);
void write_png(const std::string& path, const GrayImage& image);
RgbImage read_png(const std::string& path);  // for tests and tools; Error if unreadable

// Animated GIF, looping. Frames must all have the size given at construction. Colours are
// mapped exactly when the frame has at most 256 of them (our renders do), else to a fixed
// 6x7x6 colour cube. The file is written to "<path>.tmp" and renamed on close(), so a failed
// or interrupted write never leaves a half-written GIF under the final name.
class GifWriter {
 public:
  GifWriter(std::string path, int width, int height, int delay_centiseconds);
  ~GifWriter();  // closes if close() was not called (errors swallowed)
  GifWriter(const GifWriter&) = delete;
  GifWriter& operator=(const GifWriter&) = delete;
  void add_frame(const RgbImage& frame);
  void close();
  int frames() const { return frames_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int frames_ = 0;
};

}  // namespace cdacn::render
