#include "nn/layer_shapes.hpp"

#include "core/error.hpp"

namespace cdacn::nn {

std::vector<std::int64_t> LayerShape::weight_sizes() const {
  if (kind == Kind::Conv2d) return {out_channels, in_channels, kernel, kernel};
  return {out_channels, in_channels};
}

std::int64_t PartShape::macs() const {
  std::int64_t n = 0;
  for (const auto& l : layers) n += l.macs();
  return n;
}

namespace {

LayerShape linear(std::int64_t in, std::int64_t out) {
  LayerShape l;
  l.kind = LayerShape::Kind::Linear;
  l.in_channels = in;
  l.out_channels = out;
  return l;
}

LayerShape conv(std::int64_t in_channels, std::int64_t in_side, std::int64_t out_channels,
                std::int64_t kernel, std::int64_t stride) {
  LayerShape l;
  l.kind = LayerShape::Kind::Conv2d;
  l.in_channels = in_channels;
  l.out_channels = out_channels;
  l.kernel = kernel;
  l.stride = stride;
  l.in_side = in_side;
  l.out_side = (in_side - kernel) / stride + 1;  // no padding
  return l;
}

// Figure 5's conv stack (84 -> 20 -> 9 -> 7, 64 channels) and its fc to the features, or the
// state torso's fully connected layers; the checks and messages are TorsoImpl's.
std::vector<LayerShape> torso_layers(const NetConfig& c) {
  std::vector<LayerShape> out;
  if (c.pixels) {
    if (c.frames < 1) throw Error("network: frames must be >= 1");
    out.push_back(conv(c.frames, kInputSide, 64, 8, 4));
    out.push_back(conv(64, out.back().out_side, 64, 4, 2));
    out.push_back(conv(64, out.back().out_side, 64, 3, 1));
    out.push_back(linear(out.back().out_size(), c.features));
  } else {
    if (c.obs_dim < 1) throw Error("network: obs_dim must be >= 1");
    std::int64_t in = c.obs_dim;
    for (std::int64_t h : c.state_hidden) {
      out.push_back(linear(in, h));
      in = h;
    }
    out.push_back(linear(in, c.features));
  }
  return out;
}

}  // namespace

std::vector<PartShape> layer_shapes(const NetConfig& c) {
  // ActorCriticImpl's checks, in its order, so a refused config fails here the same way.
  if (c.action_dim < 1) throw Error("network: action_dim must be >= 1");
  const auto torso = torso_layers(c);
  const std::vector<LayerShape> actor = {linear(c.features, c.head_hidden),
                                         linear(c.head_hidden, c.action_dim)};
  // The action joins the features at the critic's first layer (thesis Figure 4).
  const std::vector<LayerShape> critic = {linear(c.features + c.action_dim, c.head_hidden),
                                          linear(c.head_hidden, 1)};
  std::vector<PartShape> parts = {{"torso", torso}};
  if (!c.consolidated) parts.push_back({"critic_torso", torso});
  parts.push_back({"actor", actor});
  parts.push_back({"critic", critic});
  if (c.twin_critics) {
    if (!c.consolidated) parts.push_back({"critic2_torso", torso});
    parts.push_back({"critic2", critic});
  }
  return parts;
}

const PartShape& find_part(const std::vector<PartShape>& parts, std::string_view name) {
  for (const auto& p : parts)
    if (p.name == name) return p;
  throw Error("network: no part '" + std::string(name) + "' in this configuration");
}

}  // namespace cdacn::nn
