#pragma once
// The actor-critic networks of thesis Figures 4 and 5 (docs/design.md).
//   pixel torso:  4x84x84 -conv 8x8/4-> 64x20x20 -conv 4x4/2-> 64x9x9 -conv 3x3/1-> 64x7x7
//                 -fc-> 256, leaky ReLU after every layer;
//   state torso:  obs -fc-> ... -fc-> 256 (leaky ReLU), replacing the conv stack;
//   actor head:   256 -> 128 -> N, tanh (actions bounded to [-1, 1]);
//   critic head:  (256 + N) -> 128 -> 1, linear.
// Consolidated (C-DACN): one torso feeds both heads; separate (DACN): each head has its own.
// Both are this one module with a switch. With twin critics (TD3) a second critic head (and,
// when separate, a second critic torso) is added; the actor always reads the first.
#include <cstdint>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/names.hpp"

namespace cdacn::nn {

// Which losses train a shared torso (consolidated networks only).
enum class TorsoRouting { Both, CriticOnly, ActorOnly };
const Names<TorsoRouting>& routing_names();  // "both", "critic", "actor"
inline TorsoRouting parse_routing(std::string_view name) { return routing_names().parse(name); }
inline std::string to_string(TorsoRouting r) { return routing_names().name(r); }

struct NetConfig {
  bool pixels = false;       // 4x84x84 uint8 frames (true) or a state vector (false)
  std::int64_t frames = 4;   // stacked frames (pixels)
  std::int64_t obs_dim = 0;  // state vector length (state)
  std::int64_t action_dim = 1;
  bool consolidated = true;
  bool twin_critics = false;  // a second critic (TD3's clipped double-Q)
  TorsoRouting routing = TorsoRouting::Both;
  std::int64_t features = 256;  // torso output
  std::int64_t head_hidden = 128;
  std::vector<std::int64_t> state_hidden{};  // extra hidden layers of the state torso
  double leaky_slope = 0.01;
  // Pixel input reordered to channels-last (NHWC) before the first conv, so oneDNN runs every
  // conv, forward and backward, without reordering (faster; docs/benchmarks.md). The same
  // maths; the sums are taken in another order, so results differ from NCHW in the last bits
  // of fp32 (tests/agent/learner_test.cpp `ChannelsLastIsTheSameMathsAsNchw` bounds the
  // difference).
  bool channels_last = true;

  int critics() const { return twin_critics ? 2 : 1; }
};

// The conv or fully connected feature extractor. Pixel input is uint8 (or float in [0, 255])
// and is scaled to [0, 1] here, so replay can keep uint8 frames.
class TorsoImpl : public torch::nn::Module {
 public:
  explicit TorsoImpl(const NetConfig& c);
  torch::Tensor forward(const torch::Tensor& obs);

 private:
  bool pixels_, channels_last_;
  torch::nn::Sequential layers_;
};
TORCH_MODULE(Torso);

class ActorHeadImpl : public torch::nn::Module {
 public:
  explicit ActorHeadImpl(const NetConfig& c);
  torch::Tensor forward(const torch::Tensor& features);  // [B, N] in [-1, 1]

 private:
  torch::nn::Linear fc1_{nullptr}, fc2_{nullptr};
  double slope_;
};
TORCH_MODULE(ActorHead);

class CriticHeadImpl : public torch::nn::Module {
 public:
  explicit CriticHeadImpl(const NetConfig& c);
  torch::Tensor forward(const torch::Tensor& features, const torch::Tensor& action);  // [B, 1]

 private:
  torch::nn::Linear fc1_{nullptr}, fc2_{nullptr};
  double slope_;
};
TORCH_MODULE(CriticHead);

class ActorCriticImpl : public torch::nn::Module {
 public:
  explicit ActorCriticImpl(const NetConfig& c);

  struct Features {
    torch::Tensor actor, critic, critic2;  // critic2 only with twin critics
  };
  // Torso features for each head. Consolidated: one torso pass, shared, with the routing's
  // detach applied (critic-only routing detaches the actor's copy and vice versa).
  Features features(const torch::Tensor& obs);
  torch::Tensor pi(const torch::Tensor& actor_features) { return actor_(actor_features); }
  torch::Tensor q(const torch::Tensor& critic_features, const torch::Tensor& action) {
    return critic_(critic_features, action);
  }
  // The second critic (twin critics only).
  torch::Tensor q2(const torch::Tensor& critic2_features, const torch::Tensor& action);
  bool twin() const { return cfg_.twin_critics; }
  // pi(s) through the actor's torso only (a separate critic's torso is not run).
  torch::Tensor act(const torch::Tensor& obs) { return pi(torso_(obs)); }

  // Parameters each optimiser owns when every parameter has one owner. A shared torso goes
  // with the loss that trains it; with routing both, the critic's. (The learner's two-Adam
  // update also gives the shared torso to the actor's optimiser: shared_torso_parameters().)
  std::vector<torch::Tensor> actor_parameters();
  std::vector<torch::Tensor> critic_parameters();
  // The torso both heads read (consolidated); empty when separate.
  std::vector<torch::Tensor> shared_torso_parameters();

  // Hard copy of every parameter and buffer from `other` (same config): target sync.
  void copy_from(ActorCriticImpl& other);
  // Soft target update (Lillicrap et al. 2015): theta <- tau * theta_other + (1 - tau) * theta
  // for every parameter; buffers are copied. tau in (0, 1].
  void blend_from(ActorCriticImpl& other, double tau);

  const NetConfig& config() const { return cfg_; }

 private:
  NetConfig cfg_;
  Torso torso_{nullptr};          // the actor's torso, or the shared one
  Torso critic_torso_{nullptr};   // only when not consolidated
  Torso critic2_torso_{nullptr};  // only when not consolidated and twin
  ActorHead actor_{nullptr};
  CriticHead critic_{nullptr};
  CriticHead critic2_{nullptr};  // only with twin critics

  // Calls f(mine, other's) for every parameter pair; Error if the architectures differ.
  template <class F>
  void for_each_parameter_pair(ActorCriticImpl& other, F&& f);
};
TORCH_MODULE(ActorCritic);

// Number of trainable scalars.
std::int64_t parameter_count(torch::nn::Module& m);

}  // namespace cdacn::nn
