#include "video/view.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace cdacn::video {

const Names<View>& view_names() {
  static const Names<View> names("view", {{"rgb", View::Rgb}, {"gray", View::Gray}});
  return names;
}

View parse_view(const std::string& name) { return view_names().parse(name); }

int view_width(const env::EnvSpec& spec, View view) {
  return view == View::Rgb ? spec.rgb_width : env::kPixelSize * kGrayScale;
}
int view_height(const env::EnvSpec& spec, View view) {
  return view == View::Rgb ? spec.rgb_height : env::kPixelSize * kGrayScale;
}

render::RgbImage render_view(const env::Env& env, View view) {
  if (view == View::Rgb) return env.render_rgb();
  std::vector<std::uint8_t> gray(env::kPixelCount);
  env.render_gray(gray);
  const int side = env::kPixelSize * kGrayScale;
  render::RgbImage img(side, side);
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x) {
      const std::uint8_t v = gray[(y / kGrayScale) * env::kPixelSize + x / kGrayScale];
      std::uint8_t* p = &img.data[(static_cast<std::size_t>(y) * side + x) * 3];
      p[0] = p[1] = p[2] = v;
    }
  return img;
}

int frame_delay_cs(const env::EnvSpec& spec) {
  const auto it = spec.config.find("dt");
  if (it == spec.config.end() || !it->is_number()) return 5;
  const double cs = std::round(it->get<double>() * 100.0);
  return static_cast<int>(std::clamp(cs, 2.0, 65535.0));
}

std::int64_t default_video_steps(const env::EnvSpec& spec) {
  constexpr std::int64_t kMax = 1000;
  return spec.max_episode_steps > 0 ? std::min(spec.max_episode_steps, kMax) : kMax;
}

}  // namespace cdacn::video
