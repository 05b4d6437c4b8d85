#include "nn/networks.hpp"

#include "core/error.hpp"

namespace cdacn::nn {

const Names<TorsoRouting>& routing_names() {
  static const Names<TorsoRouting> names("torso routing", {{"both", TorsoRouting::Both},
                                                           {"critic", TorsoRouting::CriticOnly},
                                                           {"actor", TorsoRouting::ActorOnly}});
  return names;
}

namespace {
torch::nn::LeakyReLU leaky(double slope) {
  return torch::nn::LeakyReLU(torch::nn::LeakyReLUOptions().negative_slope(slope));
}
}  // namespace

TorsoImpl::TorsoImpl(const NetConfig& c) : pixels_(c.pixels), channels_last_(c.channels_last) {
  namespace tnn = torch::nn;
  if (c.pixels) {
    if (c.frames < 1) throw Error("network: frames must be >= 1");
    // Figure 5: 84 -> 20 -> 9 -> 7.
    layers_->push_back(tnn::Conv2d(tnn::Conv2dOptions(c.frames, 64, 8).stride(4)));
    layers_->push_back(leaky(c.leaky_slope));
    layers_->push_back(tnn::Conv2d(tnn::Conv2dOptions(64, 64, 4).stride(2)));
    layers_->push_back(leaky(c.leaky_slope));
    layers_->push_back(tnn::Conv2d(tnn::Conv2dOptions(64, 64, 3).stride(1)));
    layers_->push_back(leaky(c.leaky_slope));
    layers_->push_back(tnn::Flatten());
    layers_->push_back(tnn::Linear(64 * 7 * 7, c.features));
    layers_->push_back(leaky(c.leaky_slope));
  } else {
    if (c.obs_dim < 1) throw Error("network: obs_dim must be >= 1");
    std::int64_t in = c.obs_dim;
    for (std::int64_t h : c.state_hidden) {
      layers_->push_back(tnn::Linear(in, h));
      layers_->push_back(leaky(c.leaky_slope));
      in = h;
    }
    layers_->push_back(tnn::Linear(in, c.features));
    layers_->push_back(leaky(c.leaky_slope));
  }
  register_module("layers", layers_);
}

torch::Tensor TorsoImpl::forward(const torch::Tensor& obs) {
  if (pixels_) {
    // Reorder the uint8 frames (a quarter of the float bytes); to() keeps the layout.
    const torch::Tensor x =
        channels_last_ ? obs.contiguous(torch::MemoryFormat::ChannelsLast) : obs;
    return layers_->forward(x.to(torch::kFloat32).div(255.0));
  }
  return layers_->forward(obs);
}

ActorHeadImpl::ActorHeadImpl(const NetConfig& c)
    : fc1_(register_module("fc1", torch::nn::Linear(c.features, c.head_hidden))),
      fc2_(register_module("fc2", torch::nn::Linear(c.head_hidden, c.action_dim))),
      slope_(c.leaky_slope) {}

torch::Tensor ActorHeadImpl::forward(const torch::Tensor& f) {
  return torch::tanh(fc2_(torch::leaky_relu(fc1_(f), slope_)));
}

CriticHeadImpl::CriticHeadImpl(const NetConfig& c)
    : fc1_(register_module("fc1", torch::nn::Linear(c.features + c.action_dim, c.head_hidden))),
      fc2_(register_module("fc2", torch::nn::Linear(c.head_hidden, 1))),
      slope_(c.leaky_slope) {}

torch::Tensor CriticHeadImpl::forward(const torch::Tensor& f, const torch::Tensor& a) {
  return fc2_(torch::leaky_relu(fc1_(torch::cat({f, a}, 1)), slope_));
}

ActorCriticImpl::ActorCriticImpl(const NetConfig& c) : cfg_(c) {
  if (c.action_dim < 1) throw Error("network: action_dim must be >= 1");
  torso_ = register_module("torso", Torso(c));
  if (!c.consolidated) critic_torso_ = register_module("critic_torso", Torso(c));
  actor_ = register_module("actor", ActorHead(c));
  critic_ = register_module("critic", CriticHead(c));
  if (twin()) {
    if (!c.consolidated) critic2_torso_ = register_module("critic2_torso", Torso(c));
    critic2_ = register_module("critic2", CriticHead(c));
  }
}

torch::Tensor ActorCriticImpl::q2(const torch::Tensor& critic2_features,
                                  const torch::Tensor& action) {
  if (!twin()) throw Error("network: q2() needs twin critics");
  return critic2_(critic2_features, action);
}

ActorCriticImpl::Features ActorCriticImpl::features(const torch::Tensor& obs) {
  if (!cfg_.consolidated)
    return {torso_(obs), critic_torso_(obs), twin() ? critic2_torso_(obs) : torch::Tensor()};
  const torch::Tensor f = torso_(obs);
  Features out{f, f, {}};
  if (cfg_.routing == TorsoRouting::CriticOnly) out.actor = f.detach();
  if (cfg_.routing == TorsoRouting::ActorOnly) out.critic = f.detach();
  if (twin()) out.critic2 = out.critic;
  return out;
}

namespace {
void append(std::vector<torch::Tensor>& out, torch::nn::Module& m) {
  for (auto& p : m.parameters()) out.push_back(p);
}
}  // namespace

std::vector<torch::Tensor> ActorCriticImpl::actor_parameters() {
  std::vector<torch::Tensor> ps;
  append(ps, *actor_);
  if (!cfg_.consolidated || cfg_.routing == TorsoRouting::ActorOnly) append(ps, *torso_);
  return ps;
}

std::vector<torch::Tensor> ActorCriticImpl::critic_parameters() {
  std::vector<torch::Tensor> ps;
  append(ps, *critic_);
  if (!cfg_.consolidated)
    append(ps, *critic_torso_);
  else if (cfg_.routing != TorsoRouting::ActorOnly)
    append(ps, *torso_);
  if (twin()) {
    append(ps, *critic2_);
    if (!cfg_.consolidated) append(ps, *critic2_torso_);
  }
  return ps;
}

std::vector<torch::Tensor> ActorCriticImpl::shared_torso_parameters() {
  std::vector<torch::Tensor> ps;
  if (cfg_.consolidated) append(ps, *torso_);
  return ps;
}

template <class F>
void ActorCriticImpl::for_each_parameter_pair(ActorCriticImpl& other, F&& f) {
  torch::NoGradGuard no_grad;
  auto dst = named_parameters(true);
  auto src = other.named_parameters(true);
  if (dst.size() != src.size()) throw Error("network copy: architectures differ");
  for (const auto& item : src) {
    auto* d = dst.find(item.key());
    if (!d || d->sizes() != item.value().sizes())
      throw Error("network copy: parameter '" + item.key() + "' differs");
    f(*d, item.value());
  }
  auto dst_b = named_buffers(true);
  for (const auto& item : other.named_buffers(true)) {
    if (auto* d = dst_b.find(item.key())) d->copy_(item.value());
  }
}

void ActorCriticImpl::copy_from(ActorCriticImpl& other) {
  for_each_parameter_pair(other, [](torch::Tensor& d, const torch::Tensor& s) { d.copy_(s); });
}

void ActorCriticImpl::blend_from(ActorCriticImpl& other, double tau) {
  if (!(tau > 0 && tau <= 1)) throw Error("soft update: tau must be in (0, 1]");
  for_each_parameter_pair(
      other, [tau](torch::Tensor& d, const torch::Tensor& s) { d.mul_(1.0 - tau).add_(s, tau); });
}

std::int64_t parameter_count(torch::nn::Module& m) {
  std::int64_t n = 0;
  for (const auto& p : m.parameters()) n += p.numel();
  return n;
}

}  // namespace cdacn::nn
