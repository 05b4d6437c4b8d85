// bench::layer_timings: each layer of the networks timed alone (bench.hpp).
#include <chrono>

#include <torch/torch.h>

#include "agent/actor_rules.hpp"
#include "agent/learner.hpp"
#include "bench/bench.hpp"
#include "core/error.hpp"
#include "nn/layer_shapes.hpp"

namespace cdacn::bench {

namespace {

using Clock = std::chrono::steady_clock;

std::string kind_of(const nn::LayerShape& l) {
  const std::string io = std::to_string(l.in_channels) + "->" + std::to_string(l.out_channels);
  if (l.kind == nn::LayerShape::Kind::Linear) return "linear " + io;
  return "conv " + std::to_string(l.kernel) + "x" + std::to_string(l.kernel) + "/" +
         std::to_string(l.stride) + " " + io;
}

// Median over repeats of the mean seconds per call of f.
template <class F>
double time_per_call(F&& f, int calls, int repeats) {
  for (int i = 0; i < 3; ++i) f();  // first-call set-up (oneDNN primitives, allocations)
  std::vector<double> per_call;
  for (int r = 0; r < repeats; ++r) {
    const auto start = Clock::now();
    for (int i = 0; i < calls; ++i) f();
    per_call.push_back(std::chrono::duration<double>(Clock::now() - start).count() / calls);
  }
  return median(per_call);
}

// The three passes of one layer. Counts: how often an iteration runs each.
void time_layer(const nn::LayerShape& l, const std::string& name, std::int64_t batch,
                bool channels_last, int forwards, int input_gradients, int weight_gradients,
                int calls, int repeats, std::vector<LayerTiming>& out) {
  const double flops = 2.0 * static_cast<double>(l.macs()) * static_cast<double>(batch);
  const torch::Tensor w = torch::randn(l.weight_sizes()) * 0.05;
  const torch::Tensor b = torch::zeros({l.out_channels});
  const auto add = [&](const std::string& pass, int count, double seconds) {
    out.push_back({name, kind_of(l), pass, seconds, flops, count});
  };
  if (l.kind == nn::LayerShape::Kind::Conv2d) {
    const auto layout =
        channels_last ? torch::MemoryFormat::ChannelsLast : torch::MemoryFormat::Contiguous;
    const torch::Tensor x =
        torch::rand({batch, l.in_channels, l.in_side, l.in_side}).contiguous(layout);
    const std::vector<std::int64_t> stride{l.stride, l.stride}, zero{0, 0}, one{1, 1};
    const auto forward = [&] {
      return at::convolution(x, w, b, stride, zero, one, false, zero, 1);
    };
    const torch::Tensor g = torch::randn_like(forward()).contiguous(layout);
    const auto backward = [&](std::array<bool, 3> mask) {
      return at::convolution_backward(g, x, w, std::vector<std::int64_t>{l.out_channels}, stride,
                                      zero, one, false, zero, 1, mask);
    };
    add("forward", forwards, time_per_call(forward, calls, repeats));
    add("input gradient", input_gradients,
        time_per_call(
            [&] {
              return backward({true, false, false});
            },
            calls, repeats));
    add("weight gradient", weight_gradients,
        time_per_call(
            [&] {
              return backward({false, true, true});
            },
            calls, repeats));
    return;
  }
  const torch::Tensor x = torch::rand({batch, l.in_channels});
  const torch::Tensor g = torch::randn({batch, l.out_channels});
  add("forward", forwards, time_per_call([&] { return at::linear(x, w, b); }, calls, repeats));
  add("input gradient", input_gradients, time_per_call([&] { return g.mm(w); }, calls, repeats));
  add("weight gradient", weight_gradients,
      time_per_call([&] { return std::make_pair(g.t().mm(x), g.sum(0)); }, calls, repeats));
}

}  // namespace

std::vector<LayerTiming> layer_timings(const train::TrainConfig& c, std::int64_t obs_dim,
                                       std::int64_t action_dim, int calls, int repeats) {
  if (calls < 1 || repeats < 1) throw Error("bench: calls and repeats must be >= 1");
  c10::InferenceMode inference;  // no autograd: the kernels alone
  const auto parts = nn::layer_shapes(c.net_config(obs_dim, action_dim));
  const std::int64_t batch = c.replay.batch_size;
  const bool channels_last = c.net.channels_last;
  // As iteration_flops counts: target and online forward of each torso; a shared torso trained
  // by both losses with two Adam updates is backpropagated once per loss.
  const int torsos = c.net.consolidated ? 1 : 2;
  const bool two_backwards = agent::shared_torso_in_both_optimizers(c.net, c.learner.torso_update);
  const int torso_backwards = two_backwards ? 2 : torsos;
  // Both learners evaluate Q(s, pi(s)) for the rules that read it (a third critic forward), and
  // for G and H backpropagate it to the action (a second input gradient of the critic head).
  const bool q_at_pi = agent::needs_q_at_pi(c.learner.rule);
  const bool dq_da = agent::needs_action_gradient(c.learner.rule);
  std::vector<LayerTiming> out;
  const auto& torso = nn::find_part(parts, "torso").layers;
  for (std::size_t i = 0; i < torso.size(); ++i)
    time_layer(torso[i], "torso." + std::to_string(i), batch, channels_last, 2 * torsos,
               i == 0 ? 0 : torso_backwards, torso_backwards, calls, repeats, out);
  const auto& actor = nn::find_part(parts, "actor").layers;
  for (std::size_t i = 0; i < actor.size(); ++i)
    time_layer(actor[i], "actor." + std::to_string(i), batch, channels_last, 2, 1, 1, calls,
               repeats, out);
  const auto& critic = nn::find_part(parts, "critic").layers;
  for (std::size_t i = 0; i < critic.size(); ++i)
    time_layer(critic[i], "critic." + std::to_string(i), batch, channels_last, q_at_pi ? 3 : 2,
               dq_da ? 2 : 1, 1, calls, repeats, out);
  return out;
}

}  // namespace cdacn::bench
