// PNG and GIF output: exact round trips, GIF frames as a real decoder (giflib's DGifSlurp)
// sees them, and clear errors naming the file.
#include "render/image_io.hpp"

#include <gif_lib.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using cdacn::Error;
using cdacn::render::GifWriter;
using cdacn::render::GrayImage;
using cdacn::render::read_png;
using cdacn::render::Rgb;
using cdacn::render::RgbImage;
using cdacn::render::write_png;

namespace {

using cdacn::testing::TempDir;  // removed however the test ends

void set(RgbImage& img, int x, int y, Rgb c) {
  auto* p = &img.data[(static_cast<std::size_t>(y) * img.width + x) * 3];
  p[0] = c.r;
  p[1] = c.g;
  p[2] = c.b;
}

// Every frame of a GIF as a viewer shows it: each stored rectangle painted over the previous
// picture (our writer uses "do not dispose", so that is the whole story).
struct DecodedGif {
  int width = 0, height = 0;
  std::vector<RgbImage> frames;
  std::vector<int> delays;
  bool loops = false;
};

DecodedGif decode_gif(const std::string& path) {
  int err = 0;
  GifFileType* gif = DGifOpenFileName(path.c_str(), &err);
  if (!gif) throw std::runtime_error("cannot open " + path + ": " + GifErrorString(err));
  if (DGifSlurp(gif) != GIF_OK) {
    DGifCloseFile(gif, &err);
    throw std::runtime_error("DGifSlurp failed on " + path);
  }
  DecodedGif out;
  out.width = gif->SWidth;
  out.height = gif->SHeight;
  RgbImage canvas(gif->SWidth, gif->SHeight);
  for (int i = 0; i < gif->ImageCount; ++i) {
    const SavedImage& im = gif->SavedImages[i];
    const ColorMapObject* map = im.ImageDesc.ColorMap ? im.ImageDesc.ColorMap : gif->SColorMap;
    if (!map) throw std::runtime_error("frame without a colour map");
    for (int y = 0; y < im.ImageDesc.Height; ++y)
      for (int x = 0; x < im.ImageDesc.Width; ++x) {
        const int idx = im.RasterBits[y * im.ImageDesc.Width + x];
        const GifColorType c = map->Colors[idx];
        set(canvas, im.ImageDesc.Left + x, im.ImageDesc.Top + y, {c.Red, c.Green, c.Blue});
      }
    out.frames.push_back(canvas);
    GraphicsControlBlock gcb{};
    out.delays.push_back(DGifSavedExtensionToGCB(gif, i, &gcb) == GIF_OK ? gcb.DelayTime : -1);
    for (int e = 0; e < im.ExtensionBlockCount; ++e) {
      const ExtensionBlock& b = im.ExtensionBlocks[e];
      if (b.Function == APPLICATION_EXT_FUNC_CODE && b.ByteCount == 11 &&
          std::string(reinterpret_cast<const char*>(b.Bytes), 11) == "NETSCAPE2.0")
        out.loops = true;
    }
  }
  DGifCloseFile(gif, &err);
  return out;
}

// A frame with `n` distinct colours (n <= 64*64), one per pixel, the rest black.
RgbImage many_colours(int n) {
  RgbImage img(64, 64);
  for (int i = 0; i < n; ++i)
    set(img, i % 64, i / 64,
        {static_cast<std::uint8_t>(i * 7), static_cast<std::uint8_t>(i / 3),
         static_cast<std::uint8_t>(255 - i % 200)});
  return img;
}

std::size_t distinct_colours(const RgbImage& img) {
  std::vector<std::uint32_t> c;
  for (std::size_t i = 0; i < img.data.size(); i += 3)
    c.push_back((img.data[i] << 16) | (img.data[i + 1] << 8) | img.data[i + 2]);
  std::sort(c.begin(), c.end());
  return static_cast<std::size_t>(std::unique(c.begin(), c.end()) - c.begin());
}

}  // namespace

TEST(Png, RgbRoundTripIsExact) {
  TempDir dir;
  RgbImage img(17, 5);  // odd width: rows are not a multiple of 4 bytes
  for (std::size_t i = 0; i < img.data.size(); ++i)
    img.data[i] = static_cast<std::uint8_t>(i * 37 + 11);
  const auto path = dir.file("rgb.png");
  write_png(path, img);
  const RgbImage back = read_png(path);
  EXPECT_EQ(back.width, 17);
  EXPECT_EQ(back.height, 5);
  EXPECT_EQ(back.data, img.data);
}

TEST(Png, GrayRoundTripReadsBackAsEqualChannels) {
  TempDir dir;
  GrayImage img(16, 16);
  for (std::size_t i = 0; i < img.data.size(); ++i) img.data[i] = static_cast<std::uint8_t>(i);
  const auto path = dir.file("gray.png");
  write_png(path, img);
  const RgbImage back = read_png(path);
  ASSERT_EQ(back.width, 16);
  ASSERT_EQ(back.height, 16);
  for (int i = 0; i < 256; ++i) {  // every gray level 0..255 survives exactly
    const Rgb c = back.at(i % 16, i / 16);
    EXPECT_EQ(c, (Rgb{static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i),
                      static_cast<std::uint8_t>(i)}))
        << "level " << i;
  }
}

TEST(Png, UnwritablePathIsAnErrorNamingThePath) {
  TempDir dir;
  const auto path = dir.file("no/such/dir/x.png");
  try {
    write_png(path, RgbImage(4, 4));
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

// A PNG is written as every output is (core/atomic_file.hpp): never through a symbolic link,
// dangling or not (libpng's own writer opened the name and followed it).
TEST(Png, ASymbolicLinkAtTheNameIsRefusedNotFollowed) {
  TempDir dir;
  const auto link = dir.file("link.png");
  fs::create_symlink(dir.file("target.png"), link);
  try {
    write_png(link, RgbImage(4, 4));
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()),
              "'" + link + "' is a symbolic link, not a regular file (refusing to replace it)");
  }
  EXPECT_FALSE(fs::exists(dir.file("target.png")));
  EXPECT_TRUE(fs::is_symlink(link));
  EXPECT_FALSE(fs::exists(link + ".tmp"));
}

TEST(Png, MismatchedBufferIsAnError) {
  TempDir dir;
  RgbImage img(4, 4);
  img.data.resize(10);
  EXPECT_THROW(write_png(dir.file("x.png"), img), Error);
  EXPECT_FALSE(fs::exists(dir.file("x.png")));
}

TEST(Png, ReadingMissingOrNonPngIsAnErrorNamingThePath) {
  TempDir dir;
  const auto missing = dir.file("missing.png");
  try {
    read_png(missing);
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
  const auto text = dir.file("text.png");
  std::ofstream(text) << "not a png\n";
  EXPECT_THROW(read_png(text), Error);
}

TEST(Gif, FramesDecodeToTheWrittenPixels) {
  TempDir dir;
  const auto path = dir.file("anim.gif");
  const Rgb bg{255, 255, 255}, red{204, 77, 77}, dark{0, 0, 0};
  std::vector<RgbImage> frames;
  RgbImage f(21, 13);
  for (int y = 0; y < 13; ++y)
    for (int x = 0; x < 21; ++x) set(f, x, y, bg);
  set(f, 3, 4, red);
  frames.push_back(f);
  set(f, 3, 4, bg);  // the dot moves: a small changed rectangle
  set(f, 17, 9, red);
  set(f, 0, 12, dark);
  frames.push_back(f);
  frames.push_back(f);  // unchanged frame: must still be a frame with its delay
  for (int y = 0; y < 13; ++y) set(f, 20, y, dark);  // touches the right edge
  frames.push_back(f);
  {
    GifWriter gif(path, 21, 13, 7);
    for (const auto& fr : frames) gif.add_frame(fr);
    EXPECT_EQ(gif.frames(), 4);
    gif.close();
  }
  const DecodedGif d = decode_gif(path);
  EXPECT_EQ(d.width, 21);
  EXPECT_EQ(d.height, 13);
  EXPECT_TRUE(d.loops);
  ASSERT_EQ(d.frames.size(), 4u);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(d.frames[i].data, frames[i].data) << "frame " << i;
    EXPECT_EQ(d.delays[i], 7) << "frame " << i;
  }
}

TEST(Gif, ExactUpTo256ColoursThenTheColourCube) {
  TempDir dir;
  const RgbImage exact = many_colours(255);  // + black = 256 colours
  const RgbImage cube = many_colours(256);   // + black = 257 colours
  ASSERT_EQ(distinct_colours(exact), 256u);
  ASSERT_EQ(distinct_colours(cube), 257u);
  // Separate files: within one file a later frame only stores what changed, and the
  // palette is per stored rectangle.
  const auto exact_path = dir.file("exact.gif"), cube_path = dir.file("cube.gif");
  for (const auto& [path, img] : {std::pair{exact_path, &exact}, std::pair{cube_path, &cube}}) {
    GifWriter gif(path, 64, 64, 5);
    gif.add_frame(*img);
    gif.close();
  }
  const DecodedGif e = decode_gif(exact_path);
  ASSERT_EQ(e.frames.size(), 1u);
  EXPECT_EQ(e.frames[0].data, exact.data);
  const DecodedGif d = decode_gif(cube_path);
  ASSERT_EQ(d.frames.size(), 1u);
  // Cube levels are 51 apart for red and blue, 42.5 for green: at most half that away.
  const int tolerance[3] = {26, 22, 26};
  bool all_exact = true;
  for (std::size_t i = 0; i < cube.data.size(); ++i) {
    const int diff = std::abs(int{d.frames[0].data[i]} - int{cube.data[i]});
    EXPECT_LE(diff, tolerance[i % 3]) << "byte " << i;
    all_exact = all_exact && diff == 0;
  }
  EXPECT_FALSE(all_exact);  // it really was quantised
  EXPECT_LE(distinct_colours(d.frames[0]), 252u);
}

TEST(Gif, WrittenToTmpAndRenamedOnClose) {
  TempDir dir;
  const auto path = dir.file("a.gif");
  GifWriter gif(path, 8, 8, 5);
  gif.add_frame(RgbImage(8, 8));
  EXPECT_FALSE(fs::exists(path));
  EXPECT_TRUE(fs::exists(path + ".tmp"));
  gif.close();
  EXPECT_TRUE(fs::exists(path));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  EXPECT_THROW(gif.add_frame(RgbImage(8, 8)), Error);
}

TEST(Gif, WriterDestroyedWithoutCloseLeavesNothing) {
  TempDir dir;
  const auto path = dir.file("abandoned.gif");
  {
    GifWriter gif(path, 8, 8, 5);
    gif.add_frame(RgbImage(8, 8));
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
}

TEST(Gif, UnwritablePathIsAnErrorNamingThePath) {
  TempDir dir;
  const auto path = dir.file("missing_dir/a.gif");
  try {
    GifWriter gif(path, 8, 8, 5);
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(Gif, WrongFrameSizeIsAnErrorNamingThePathAndSizes) {
  TempDir dir;
  const auto path = dir.file("a.gif");
  GifWriter gif(path, 8, 8, 5);
  try {
    gif.add_frame(RgbImage(8, 9));
    FAIL() << "expected Error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find("8x9"), std::string::npos) << msg;
    EXPECT_NE(msg.find("expected 8x8"), std::string::npos) << msg;
  }
}

TEST(Gif, CloseWithoutFramesIsAnError) {
  TempDir dir;
  const auto path = dir.file("empty.gif");
  GifWriter gif(path, 8, 8, 5);
  EXPECT_THROW(gif.close(), Error);
  EXPECT_FALSE(fs::exists(path));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
}

TEST(Gif, BadSizeOrDelayIsAnError) {
  TempDir dir;
  EXPECT_THROW(GifWriter(dir.file("a.gif"), 0, 8, 5), Error);
  EXPECT_THROW(GifWriter(dir.file("a.gif"), 8, 8, -1), Error);
  EXPECT_FALSE(fs::exists(dir.file("a.gif.tmp")));
}
