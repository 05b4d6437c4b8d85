// The videos' library (src/video/): what a frame shows, its size and delay, the policies by
// name and one episode into a GIF, as `cdacn render`, `demo` and `video` use them.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <vector>

#include "core/error.hpp"
#include "env/registry.hpp"
#include "render/image_io.hpp"
#include "test_util.hpp"
#include "video/episode.hpp"
#include "video/policy.hpp"
#include "video/view.hpp"

namespace cdacn::video {
namespace {

namespace fs = std::filesystem;

TEST(VideoView, TheGrayViewIsTheObservationScaledUp) {
  const auto env = env::make_env("acrobot");
  env->reset(3);
  const env::EnvSpec& spec = env->spec();
  EXPECT_EQ(view_names().labels(), (std::vector<std::string>{"rgb", "gray"}));
  EXPECT_EQ(parse_view("gray"), View::Gray);
  EXPECT_EQ(testing::error_of([] { parse_view("hsv"); }), "unknown view 'hsv' (known: rgb, gray)");
  const render::RgbImage rgb = render_view(*env, View::Rgb);
  EXPECT_EQ(rgb.width, view_width(spec, View::Rgb));
  EXPECT_EQ(rgb.height, view_height(spec, View::Rgb));
  const render::RgbImage gray = render_view(*env, View::Gray);
  ASSERT_EQ(gray.width, env::kPixelSize * kGrayScale);
  ASSERT_EQ(gray.width, view_width(spec, View::Gray));
  ASSERT_EQ(gray.height, view_height(spec, View::Gray));
  std::vector<std::uint8_t> frame(env::kPixelCount);
  env->render_gray(frame);
  for (int y = 0; y < gray.height; y += 7)
    for (int x = 0; x < gray.width; x += 5) {
      const std::uint8_t v = frame[(y / kGrayScale) * env::kPixelSize + x / kGrayScale];
      const std::uint8_t* p = &gray.data[(static_cast<std::size_t>(y) * gray.width + x) * 3];
      ASSERT_EQ(p[0], v);
      ASSERT_EQ(p[1], v);
      ASSERT_EQ(p[2], v);
    }
}

TEST(VideoView, DelayAndLengthFollowTheSpec) {
  EXPECT_EQ(frame_delay_cs(env::env_spec("acrobot")), 5);  // dt 0.05 s
  EXPECT_EQ(frame_delay_cs(env::env_spec("acrobot", {{"dt", "0.2"}})), 20);
  EXPECT_EQ(frame_delay_cs(env::env_spec("acrobot", {{"dt", "0.001"}})), 2);  // at least 2 cs
  EXPECT_EQ(default_video_steps(env::env_spec("acrobot")), 500);              // its time limit
  EXPECT_EQ(default_video_steps(env::env_spec("acrobot", {{"max_episode_steps", "5000"}})), 1000);
}

TEST(VideoPolicy, EveryNameActsAndAnUnknownOneIsAnError) {
  const auto& info = env::env_info("acrobot");
  const auto env = info.make({});
  env->reset(0);
  std::vector<double> a(static_cast<std::size_t>(env->spec().action_dim), 0.5);
  for (const auto& name : kPolicies) EXPECT_NO_THROW(make_policy(name, info, *env, 1)(*env, a));
  make_policy("random", info, *env, 1)(*env, a);
  for (double x : a) EXPECT_LE(std::abs(x), 1.0);
  make_policy("zero", info, *env, 1)(*env, a);
  EXPECT_EQ(a, std::vector<double>(a.size(), 0.0));
  std::vector<double> b(a.size());
  make_policy("random", info, *env, 9)(*env, a);
  make_policy("random", info, *env, 9)(*env, b);
  EXPECT_EQ(a, b);  // seeded
  EXPECT_EQ(testing::error_of([&] { make_policy("greedy", info, *env, 0); }),
            "unknown policy 'greedy' (known: scripted, random, zero)");
}

TEST(VideoEpisode, OneFrameAfterResetAndOneAfterEveryStep) {
  testing::TempDir dir;
  const auto& info = env::env_info("acrobot");
  const auto env = info.make({});
  const env::EnvSpec& spec = env->spec();
  render::GifWriter gif(dir.file("e.gif"), view_width(spec, View::Gray),
                        view_height(spec, View::Gray), frame_delay_cs(spec));
  const Policy zero = make_policy("zero", info, *env, 0);
  const EpisodeSummary s = record_episode(*env, zero, 4, 12, View::Gray, gif);
  EXPECT_EQ(s.steps, 12);
  EXPECT_FALSE(s.ended);
  EXPECT_EQ(gif.frames(), 13);
  EXPECT_EQ(s.last_frame.width, view_width(spec, View::Gray));
  gif.close();
  EXPECT_TRUE(fs::is_regular_file(dir.file("e.gif")));
}

}  // namespace
}  // namespace cdacn::video
