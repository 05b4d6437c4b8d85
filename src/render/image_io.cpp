#include "render/image_io.hpp"

#include <algorithm>
#include <array>
#include <cstring>
#include <optional>
#include <vector>

#include <gif_lib.h>
#include <png.h>

#include "core/atomic_file.hpp"
#include "core/error.hpp"

namespace cdacn::render {

// ---------------------------------------------------------------------------------------------
// PNG, through libpng's "simplified API": it reports failures in png_image::message instead of
// longjmp, so no setjmp is needed around C++ objects.

namespace {

void write_png_pixels(const std::string& path, int width, int height, std::size_t size,
                      std::uint32_t format, const std::uint8_t* pixels) {
  const std::size_t channels = format == PNG_FORMAT_RGB ? 3 : 1;
  if (width <= 0 || height <= 0)
    throw Error("cannot write PNG '" + path + "': the image is empty (" + std::to_string(width) +
                "x" + std::to_string(height) + ")");
  if (size != static_cast<std::size_t>(width) * height * channels)
    throw Error("cannot write PNG '" + path + "': pixel buffer does not match " +
                std::to_string(width) + "x" + std::to_string(height));
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  img.width = static_cast<png_uint_32>(width);
  img.height = static_cast<png_uint_32>(height);
  img.format = format;
  // Encoded in memory, then written atomically (core/atomic_file.hpp): never a partial file
  // under the name, and never through a symbolic link (libpng's own writer follows one).
  png_alloc_size_t bytes = 0;
  std::vector<std::uint8_t> encoded;
  if (png_image_write_get_memory_size(img, bytes, 0, pixels, 0, nullptr)) {
    encoded.resize(bytes);
    if (!png_image_write_to_memory(&img, encoded.data(), &bytes, 0, pixels, 0, nullptr)) bytes = 0;
  }
  if (bytes == 0) {
    const std::string why = img.message;
    png_image_free(&img);
    throw Error("cannot write PNG '" + path + "': " + why);
  }
  write_file_atomically(path, std::string_view(reinterpret_cast<const char*>(encoded.data()),
                                               static_cast<std::size_t>(bytes)));
}

}  // namespace

void write_png(const std::string& path, const RgbImage& image) {
  write_png_pixels(path, image.width, image.height, image.data.size(), PNG_FORMAT_RGB,
                   image.data.data());
}

void write_png(const std::string& path, const GrayImage& image) {
  write_png_pixels(path, image.width, image.height, image.data.size(), PNG_FORMAT_GRAY,
                   image.data.data());
}

RgbImage read_png(const std::string& path) {
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, path.c_str())) {
    const std::string why = img.message;
    png_image_free(&img);
    throw Error("cannot read PNG '" + path + "': " + why);
  }
  img.format = PNG_FORMAT_RGB;
  RgbImage out(static_cast<int>(img.width), static_cast<int>(img.height));
  const png_color black{0, 0, 0};  // only used if the file has alpha to flatten
  if (!png_image_finish_read(&img, &black, out.data.data(), 0, nullptr)) {
    const std::string why = img.message;
    png_image_free(&img);
    throw Error("cannot read PNG '" + path + "': " + why);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// GIF

namespace {

// The colours of one frame region: an open-addressing table from 24-bit colour to palette
// index that gives up at 257 colours (then the fixed colour cube is used).
class ExactPalette {
 public:
  // Index of the colour, adding it; -1 once the palette would exceed 256 entries.
  int index_of(std::uint32_t rgb) {
    const std::uint32_t key = rgb | 0x1000000u;  // 0 marks an empty slot
    std::size_t slot = (rgb * 2654435761u) >> (32 - kBits);
    while (true) {
      if (keys_[slot] == key) return index_[slot];
      if (keys_[slot] == 0) break;
      slot = (slot + 1) & (kSlots - 1);
    }
    if (colours_.size() == 256) return -1;
    keys_[slot] = key;
    index_[slot] = static_cast<std::uint8_t>(colours_.size());
    colours_.push_back(rgb);
    return index_[slot];
  }
  const std::vector<std::uint32_t>& colours() const { return colours_; }

 private:
  static constexpr int kBits = 10;  // 1024 slots for <= 256 keys: short probe runs
  static constexpr std::size_t kSlots = std::size_t{1} << kBits;
  std::array<std::uint32_t, kSlots> keys_{};
  std::array<std::uint8_t, kSlots> index_{};
  std::vector<std::uint32_t> colours_;
};

// The fallback palette: 6 levels of red, 7 of green (the eye is most sensitive to it), 6 of
// blue = 252 colours, each channel rounded to its nearest level.
constexpr int kCubeR = 6, kCubeG = 7, kCubeB = 6;

int cube_level(int v, int levels) { return (v * (levels - 1) + 127) / 255; }
int cube_value(int level, int levels) { return (level * 255 + (levels - 1) / 2) / (levels - 1); }
std::uint8_t cube_index(const std::uint8_t* p) {
  return static_cast<std::uint8_t>((cube_level(p[0], kCubeR) * kCubeG + cube_level(p[1], kCubeG)) *
                                       kCubeB +
                                   cube_level(p[2], kCubeB));
}

struct Rect {
  int x = 0, y = 0, w = 0, h = 0;
};

// The smallest rectangle containing every pixel that differs between two frames; a 1x1
// rectangle when none does (a GIF frame needs at least one pixel to carry its delay).
Rect changed_rect(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b, int width,
                  int height) {
  int x0 = width, y0 = height, x1 = -1, y1 = -1;
  for (int y = 0; y < height; ++y) {
    const std::uint8_t* pa = &a[static_cast<std::size_t>(y) * width * 3];
    const std::uint8_t* pb = &b[static_cast<std::size_t>(y) * width * 3];
    if (std::memcmp(pa, pb, static_cast<std::size_t>(width) * 3) == 0) continue;
    y0 = std::min(y0, y);
    y1 = y;
    for (int x = 0; x < width; ++x)
      if (std::memcmp(pa + 3 * x, pb + 3 * x, 3) != 0) {
        x0 = std::min(x0, x);
        x1 = std::max(x1, x);
      }
  }
  if (y1 < 0) return {0, 0, 1, 1};
  return {x0, y0, x1 - x0 + 1, y1 - y0 + 1};
}

std::uint32_t pack(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 16) | (std::uint32_t{p[1]} << 8) | p[2];
}

}  // namespace

struct GifWriter::Impl {
  std::string path;
  std::optional<AtomicFile> file;  // "<path>.tmp" until close() commits it
  int width = 0, height = 0, delay = 0;
  GifFileType* gif = nullptr;
  std::vector<std::uint8_t> previous;  // the last frame, to find what changed
  std::vector<GifPixelType> indices;
  std::vector<GifColorType> colours;

  [[noreturn]] void fail(const std::string& what) const {
    throw Error("cannot write GIF '" + path + "': " + what);
  }
  void check(int status) const {
    if (status == GIF_ERROR) fail(GifErrorString(gif->Error));
  }
  // Closes and deletes the temporary file (nothing under the final name).
  void abandon() {
    if (gif) EGifCloseFile(gif, nullptr);
    gif = nullptr;
    file.reset();
  }

  // giflib's output callback: the bytes go to the atomic file's stream; a short count makes
  // giflib report a write error.
  static int write_bytes(GifFileType* g, const GifByteType* data, int n) {
    std::ostream& os = static_cast<Impl*>(g->UserData)->file->stream();
    os.write(reinterpret_cast<const char*>(data), n);
    return os ? n : 0;
  }

  void open() {
    // Through a stream rather than EGifOpenFileName, which creates files readable only by
    // their owner (0600); this gives the usual 0666 & ~umask.
    file.emplace(path);
    int err = 0;
    gif = EGifOpen(this, &Impl::write_bytes, &err);
    if (!gif) fail(GifErrorString(err));
    EGifSetGifVersion(gif, true);  // GIF89a: needed for delays and looping
    check(EGifPutScreenDesc(gif, width, height, 8, 0, nullptr));
    // The NETSCAPE2.0 application extension with loop count 0: repeat forever.
    check(EGifPutExtensionLeader(gif, APPLICATION_EXT_FUNC_CODE));
    check(EGifPutExtensionBlock(gif, 11, "NETSCAPE2.0"));
    const unsigned char loop[3] = {1, 0, 0};
    check(EGifPutExtensionBlock(gif, 3, loop));
    check(EGifPutExtensionTrailer(gif));
  }

  // Palette indices for the rectangle, exact when it has <= 256 colours.
  void index_rect(const std::uint8_t* rgb, Rect r) {
    indices.resize(static_cast<std::size_t>(r.w) * r.h);
    ExactPalette palette;
    bool exact = true;
    std::size_t k = 0;
    for (int y = r.y; y < r.y + r.h && exact; ++y)
      for (int x = r.x; x < r.x + r.w; ++x) {
        const int i = palette.index_of(pack(rgb + (static_cast<std::size_t>(y) * width + x) * 3));
        if (i < 0) {
          exact = false;
          break;
        }
        indices[k++] = static_cast<GifPixelType>(i);
      }
    if (exact) {
      const int n = std::max<int>(2, static_cast<int>(palette.colours().size()));
      colours.assign(std::size_t{1} << GifBitSize(n), GifColorType{0, 0, 0});
      for (std::size_t i = 0; i < palette.colours().size(); ++i) {
        const std::uint32_t c = palette.colours()[i];
        colours[i] = {static_cast<GifByteType>(c >> 16), static_cast<GifByteType>(c >> 8),
                      static_cast<GifByteType>(c)};
      }
      return;
    }
    colours.assign(256, GifColorType{0, 0, 0});
    for (int ri = 0; ri < kCubeR; ++ri)
      for (int gi = 0; gi < kCubeG; ++gi)
        for (int bi = 0; bi < kCubeB; ++bi)
          colours[(ri * kCubeG + gi) * kCubeB + bi] = {
              static_cast<GifByteType>(cube_value(ri, kCubeR)),
              static_cast<GifByteType>(cube_value(gi, kCubeG)),
              static_cast<GifByteType>(cube_value(bi, kCubeB))};
    k = 0;
    for (int y = r.y; y < r.y + r.h; ++y)
      for (int x = r.x; x < r.x + r.w; ++x)
        indices[k++] = cube_index(rgb + (static_cast<std::size_t>(y) * width + x) * 3);
  }

  void write_frame(const std::uint8_t* rgb, Rect r) {
    index_rect(rgb, r);
    // Graphics control: the delay, and "leave this frame in place" so the next frame only
    // has to store what changed.
    GraphicsControlBlock gcb{};
    gcb.DisposalMode = DISPOSE_DO_NOT;
    gcb.UserInputFlag = false;
    gcb.DelayTime = delay;
    gcb.TransparentColor = NO_TRANSPARENT_COLOR;
    GifByteType ext[4];
    const std::size_t n = EGifGCBToExtension(&gcb, ext);
    check(EGifPutExtension(gif, GRAPHICS_EXT_FUNC_CODE, static_cast<int>(n), ext));

    ColorMapObject* map = GifMakeMapObject(static_cast<int>(colours.size()), colours.data());
    if (!map) fail("out of memory for the colour map");
    const int status = EGifPutImageDesc(gif, r.x, r.y, r.w, r.h, false, map);
    GifFreeMapObject(map);  // EGifPutImageDesc keeps its own copy
    check(status);
    for (int y = 0; y < r.h; ++y)
      check(EGifPutLine(gif, &indices[static_cast<std::size_t>(y) * r.w], r.w));
  }
};

GifWriter::GifWriter(std::string path, int width, int height, int delay_centiseconds)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = std::move(path);
  if (width < 1 || height < 1 || width > 65535 || height > 65535)
    impl_->fail("frame size " + std::to_string(width) + "x" + std::to_string(height) +
                " is outside 1..65535");
  if (delay_centiseconds < 0 || delay_centiseconds > 65535)
    impl_->fail("frame delay " + std::to_string(delay_centiseconds) + " cs is outside 0..65535");
  impl_->width = width;
  impl_->height = height;
  impl_->delay = delay_centiseconds;
  try {
    impl_->open();
  } catch (...) {
    impl_->abandon();
    throw;
  }
}

GifWriter::~GifWriter() {
  if (impl_ && impl_->gif) impl_->abandon();
}

void GifWriter::add_frame(const RgbImage& frame) {
  Impl& m = *impl_;
  if (!m.gif) m.fail("add_frame() after close() or after a failed write");
  if (frame.width != m.width || frame.height != m.height ||
      frame.data.size() != static_cast<std::size_t>(m.width) * m.height * 3)
    m.fail("frame " + std::to_string(frames_ + 1) + " is " + std::to_string(frame.width) + "x" +
           std::to_string(frame.height) + ", expected " + std::to_string(m.width) + "x" +
           std::to_string(m.height));
  const Rect r = frames_ == 0 ? Rect{0, 0, m.width, m.height}
                              : changed_rect(m.previous, frame.data, m.width, m.height);
  try {
    m.write_frame(frame.data.data(), r);
  } catch (...) {
    m.abandon();
    throw;
  }
  m.previous = frame.data;
  ++frames_;
}

void GifWriter::close() {
  Impl& m = *impl_;
  if (!m.gif) m.fail("close() called twice or after a failed write");
  if (frames_ == 0) {
    m.abandon();
    m.fail("no frames were added");
  }
  int err = 0;
  const int status = EGifCloseFile(m.gif, &err);
  m.gif = nullptr;
  if (status == GIF_ERROR) {
    m.file.reset();
    m.fail(GifErrorString(err));
  }
  m.file->commit();  // Error naming the path; the temporary is gone either way
  m.file.reset();
}

}  // namespace cdacn::render
