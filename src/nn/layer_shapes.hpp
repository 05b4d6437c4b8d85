#pragma once
// The layer shapes of the actor-critic networks (thesis Figures 4 and 5, docs/design.md),
// computed from a NetConfig without building a module: one place that knows the sizes, so the
// bench's FLOP count (docs/benchmarks.md) is read from it rather than copied by hand.
// tests/bench/bench_test.cpp checks every shape against a built nn::ActorCritic.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "nn/networks.hpp"

namespace cdacn::nn {

// Side of the square pixel input (thesis Figure 5: 84x84 frames).
inline constexpr std::int64_t kInputSide = 84;

// One layer with weights; activations and the flatten carry no multiply-accumulates.
struct LayerShape {
  enum class Kind { Conv2d, Linear };
  Kind kind = Kind::Linear;
  std::int64_t in_channels = 0, out_channels = 0;  // Linear: input and output features
  std::int64_t kernel = 1, stride = 1;             // Conv2d: square kernel, no padding
  std::int64_t in_side = 1, out_side = 1;          // Conv2d: square feature maps; Linear: 1

  std::int64_t in_size() const { return in_channels * in_side * in_side; }      // per sample
  std::int64_t out_size() const { return out_channels * out_side * out_side; }  // per sample
  // The torch weight's sizes: {out, in, k, k} (Conv2d) or {out, in} (Linear); bias {out}.
  std::vector<std::int64_t> weight_sizes() const;
  // Multiply-accumulates of the forward pass per sample: each output takes in * k * k.
  std::int64_t macs() const { return out_size() * in_channels * kernel * kernel; }
};

// A torso or head: the ActorCritic submodule of the same name.
struct PartShape {
  std::string name;  // "torso", "critic_torso", "actor", "critic", "critic2_torso", "critic2"
  std::vector<LayerShape> layers;  // in forward order
  std::int64_t macs() const;       // per sample, all layers
};

// Every part ActorCritic(c) registers, in its registration order (the actor's or shared torso,
// the critic's torso when separate, the actor and critic heads, then the twin critic's torso
// when separate and its head). Error for a config the network refuses, with its message.
std::vector<PartShape> layer_shapes(const NetConfig& c);

// The part called `name`; Error if the config has none.
const PartShape& find_part(const std::vector<PartShape>& parts, std::string_view name);

}  // namespace cdacn::nn
