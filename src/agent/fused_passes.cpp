#include "agent/fused_passes.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "core/error.hpp"
#include "nn/dense.hpp"
#include "nn/layer_shapes.hpp"
#include "nn/optim_state_key.hpp"

namespace cdacn::agent::fused {

namespace dense = nn::dense;

float* data(const torch::Tensor& t) { return t.data_ptr<float>(); }

std::vector<const Dense*> all_layers(const Layers& l) {
  std::vector<const Dense*> out;
  for (const auto& d : l.torso) out.push_back(&d);
  for (const auto& d : l.critic_torso) out.push_back(&d);
  for (const Dense* d : {&l.actor1, &l.actor2, &l.critic1, &l.critic2}) out.push_back(d);
  return out;
}
std::size_t actor1_index(const Layers& l) { return l.torso.size() + l.critic_torso.size(); }

std::vector<const Conv*> all_convs(const Layers& l) {
  std::vector<const Conv*> out;
  for (const auto& c : l.conv) out.push_back(&c);
  for (const auto& c : l.critic_conv) out.push_back(&c);
  return out;
}

Layers layers_of(nn::ActorCriticImpl& net) {
  Layers l;
  const auto params = net.named_parameters(/*recurse=*/true);
  const auto dense = [&](const std::string& prefix) {
    const auto* w = params.find(prefix + ".weight");
    const auto* b = params.find(prefix + ".bias");
    if (!w || !b || w->dim() != 2) throw Error("fused learner: no linear layer '" + prefix + "'");
    if (w->scalar_type() != torch::kFloat32 || !w->is_contiguous() || !b->is_contiguous())
      throw Error("fused learner: layer '" + prefix + "' is not contiguous fp32");
    return Dense{*w, *b, w->size(1), w->size(0)};
  };
  const auto shapes = nn::layer_shapes(net.config());
  for (const std::string torso : {"torso", "critic_torso"}) {
    const std::string head = torso + ".layers.";
    auto& denses = torso == "torso" ? l.torso : l.critic_torso;
    auto& convs = torso == "torso" ? l.conv : l.critic_conv;
    std::vector<nn::LayerShape> conv_shapes;
    if (net.config().consolidated && torso == "critic_torso") continue;
    for (const auto& s : nn::find_part(shapes, torso).layers)
      if (s.kind == nn::LayerShape::Kind::Conv2d) conv_shapes.push_back(s);
    for (const auto& item : params) {
      const std::string& key = item.key();
      if (key.rfind(head, 0) != 0 || key.size() <= 7 || key.substr(key.size() - 7) != ".weight")
        continue;
      const std::string prefix = key.substr(0, key.size() - 7);
      if (item.value().dim() == 2) {
        denses.push_back(dense(prefix));
        continue;
      }
      const auto* b = params.find(prefix + ".bias");
      const torch::Tensor& w = item.value();
      if (convs.size() >= conv_shapes.size() || !b || w.dim() != 4)
        throw Error("fused learner: no conv layer '" + prefix + "'");
      const nn::LayerShape& s = conv_shapes[convs.size()];
      if (w.scalar_type() != torch::kFloat32 || !w.is_contiguous() || !b->is_contiguous() ||
          w.sizes() != torch::IntArrayRef(s.weight_sizes()))
        throw Error("fused learner: conv layer '" + prefix + "' is not contiguous fp32 OIHW");
      convs.push_back(Conv{w, *b, {s.in_channels, s.out_channels, s.kernel, s.stride, s.in_side}});
    }
  }
  l.actor1 = dense("actor.fc1");
  l.actor2 = dense("actor.fc2");
  l.critic1 = dense("critic.fc1");
  l.critic2 = dense("critic.fc2");
  return l;
}

Gradients zero_gradients(const Layers& l) {
  Gradients g;
  for (const Dense* d : all_layers(l)) {
    g.weight.emplace_back(static_cast<std::size_t>(d->in * d->out), 0.0f);
    g.bias.emplace_back(static_cast<std::size_t>(d->out), 0.0f);
  }
  for (const Conv* c : all_convs(l)) {
    g.conv_weight.emplace_back(static_cast<std::size_t>(c->weight.numel()), 0.0f);
    g.conv_bias.emplace_back(static_cast<std::size_t>(c->bias.numel()), 0.0f);
  }
  return g;
}

void size_pass(Pass& p, std::int64_t rows, const std::vector<std::int64_t>& outs,
               std::int64_t input, const std::vector<Conv>& convs, float slope) {
  p.input.assign(static_cast<std::size_t>(rows * input), 0.0f);
  p.conv.reset();
  if (!convs.empty()) {
    std::vector<nn::conv::Shape> shapes;
    for (const Conv& c : convs) shapes.push_back(c.shape);
    p.conv = std::make_unique<nn::conv::Stack>(shapes, rows, slope);
  }
  p.z.resize(outs.size());
  p.h.resize(outs.size());
  for (std::size_t l = 0; l < outs.size(); ++l) {
    p.z[l].assign(static_cast<std::size_t>(rows * outs[l]), 0.0f);
    p.h[l].assign(static_cast<std::size_t>(rows * outs[l]), 0.0f);
  }
}

std::vector<std::int64_t> outs_of(const std::vector<Dense>& layers) {
  std::vector<std::int64_t> outs;
  for (const auto& d : layers) outs.push_back(d.out);
  return outs;
}

namespace {
void leaky(const dense::Kernels& k, const Buffer& z, float slope, Buffer& h) {
  k.leaky_relu(z.data(), static_cast<std::int64_t>(z.size()), slope, h.data());
}
}  // namespace

const float* torso_forward(const dense::Kernels& k, const std::vector<Dense>& layers,
                           const float* obs, std::int64_t rows, float slope, Pass& p) {
  const float* x = obs;
  for (std::size_t l = 0; l < layers.size(); ++l) {
    const Dense& d = layers[l];
    k.forward(x, rows, d.in, data(d.weight), data(d.bias), d.out, p.z[l].data());
    leaky(k, p.z[l], slope, p.h[l]);
    x = p.h[l].data();
  }
  return x;
}

const float* pixel_torso_forward(const dense::Kernels& k, const std::vector<Conv>& convs,
                                 const std::vector<Dense>& layers, const std::uint8_t* frames,
                                 std::int64_t rows, float slope, Pass& p) {
  std::vector<const float*> weights, biases;
  for (const Conv& c : convs) {
    weights.push_back(data(c.weight));
    biases.push_back(data(c.bias));
  }
  return torso_forward(k, layers, p.conv->forward(frames, weights, biases), rows, slope, p);
}

const float* actor_forward(const dense::Kernels& k, const Layers& l, const float* f,
                           std::int64_t rows, float slope, Pass& p) {
  k.forward(f, rows, l.actor1.in, data(l.actor1.weight), data(l.actor1.bias), l.actor1.out,
            p.z[0].data());
  leaky(k, p.z[0], slope, p.h[0]);
  k.forward(p.h[0].data(), rows, l.actor2.in, data(l.actor2.weight), data(l.actor2.bias),
            l.actor2.out, p.z[1].data());
  std::transform(p.z[1].begin(), p.z[1].end(), p.h[1].begin(),
                 [](float z) { return std::tanh(z); });
  return p.h[1].data();
}

const float* critic_forward(const dense::Kernels& k, const Layers& l, const float* f,
                            const float* a, std::int64_t rows, std::int64_t features,
                            std::int64_t actions, float slope, Pass& p) {
  const std::int64_t in = features + actions;
  for (std::int64_t i = 0; i < rows; ++i) {
    std::copy_n(f + i * features, features, p.input.data() + i * in);
    std::copy_n(a + i * actions, actions, p.input.data() + i * in + features);
  }
  k.forward(p.input.data(), rows, in, data(l.critic1.weight), data(l.critic1.bias), l.critic1.out,
            p.z[0].data());
  leaky(k, p.z[0], slope, p.h[0]);
  k.forward(p.h[0].data(), rows, l.critic2.in, data(l.critic2.weight), data(l.critic2.bias), 1,
            p.z[1].data());
  p.h[1] = p.z[1];
  return p.h[1].data();
}

const torch::optim::AdamOptions& adam_options(torch::optim::Adam& opt) {
  return static_cast<const torch::optim::AdamOptions&>(opt.param_groups().at(0).options());
}

torch::optim::AdamParamState& adam_state(torch::optim::Adam& opt, const torch::Tensor& p) {
  auto& states = opt.state();
  const auto key = nn::optim_state_key(opt, p);
  auto it = states.find(key);
  if (it == states.end()) {
    auto s = std::make_unique<torch::optim::AdamParamState>();
    s->step(0);
    s->exp_avg(torch::zeros_like(p, torch::MemoryFormat::Preserve));
    s->exp_avg_sq(torch::zeros_like(p, torch::MemoryFormat::Preserve));
    it = states.emplace(key, std::move(s)).first;
  }
  auto& s = static_cast<torch::optim::AdamParamState&>(*it->second);
  // A state read from a checkpoint is used through raw pointers: it must be dense fp32 of the
  // parameter's size (made so if only the layout differs).
  for (const bool first : {true, false}) {
    const torch::Tensor& t = first ? s.exp_avg() : s.exp_avg_sq();
    if (!t.defined() || t.scalar_type() != torch::kFloat32 || t.sizes() != p.sizes())
      throw Error("fused learner: an Adam state does not match its parameter's shape");
    if (!t.is_contiguous()) {
      if (first)
        s.exp_avg(t.contiguous());
      else
        s.exp_avg_sq(t.contiguous());
    }
  }
  return s;
}

}  // namespace cdacn::agent::fused
