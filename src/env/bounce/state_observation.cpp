// Bounce's state observation (docs/env/bounce.md, "Observation, physical state"): the ball and
// paddle inputs, then what Config::state_blocks asks for about the wall; and the physical
// state's names.
#include <string>

#include "env/bounce/bounce.hpp"

namespace cdacn::env {

void Bounce::add_state_observation(const Config& c, EnvSpec& s) {
  const auto n = static_cast<std::size_t>(c.block_rows * c.block_cols);
  // Positions over the box size, velocities over max_speed(), blocks +1 green / -1 red /
  // 0 broken. A falling ball is re-served once its top passes the bottom edge, so y stays
  // below height + radius; the bound has one more radius of slack for float rounding.
  s.observation.low = {0.0, 0.0, -1.0, -1.0, 0.0};
  s.observation.high = {1.0, (c.height + 2 * c.ball_radius) / c.height, 1.0, 1.0, 1.0};
  s.observation_names = {"ball_x", "ball_y", "ball_vx", "ball_vy", "paddle_x"};
  s.physical_state_names = {"ball_x", "ball_y", "ball_vx", "ball_vy", "paddle_x"};
  for (std::size_t i = 0; i < n; ++i)
    s.physical_state_names.push_back("block_" + std::to_string(i));
  const auto input = [&s](const std::string& name, double low, double high) {
    s.observation.low.push_back(low);
    s.observation.high.push_back(high);
    s.observation_names.push_back(name);
  };
  if (c.state_blocks == "codes" || c.state_blocks == "scaled") {
    const double bound = c.state_blocks == "codes" ? 1.0 : 1.0 / static_cast<double>(n);
    for (std::size_t i = 0; i < n; ++i) input("block_" + std::to_string(i), -bound, bound);
  } else if (c.state_blocks == "counts") {
    input("green_fraction", 0.0, 1.0);
    input("red_fraction", 0.0, 1.0);
  }
}

void Bounce::observe(std::span<float> out) const {
  out[0] = static_cast<float>(x_ / cfg_.width);
  out[1] = static_cast<float>(y_ / cfg_.height);
  out[2] = static_cast<float>(vx_ / max_speed_);
  out[3] = static_cast<float>(vy_ / max_speed_);
  out[4] = static_cast<float>(paddle_x_ / cfg_.width);
  const auto code = [this](std::size_t i) {
    return blocks_[i] == kGreen ? 1.0f : blocks_[i] == kRed ? -1.0f : 0.0f;
  };
  const std::string& mode = cfg_.state_blocks;
  const float n = static_cast<float>(blocks_.size());
  if (mode == "codes") {
    for (std::size_t i = 0; i < blocks_.size(); ++i) out[kStateHead + i] = code(i);
  } else if (mode == "scaled") {
    for (std::size_t i = 0; i < blocks_.size(); ++i) out[kStateHead + i] = code(i) / n;
  } else if (mode == "counts") {
    std::size_t green = 0, red = 0;
    for (const std::uint8_t b : blocks_) {
      green += b == kGreen;
      red += b == kRed;
    }
    out[kStateHead] = static_cast<float>(green) / n;
    out[kStateHead + 1] = static_cast<float>(red) / n;
  }
}

}  // namespace cdacn::env
