#pragma once
// Learner::update for the small networks of state observations, without autograd: the
// forward and backward passes of Algorithm 2 steps 4-7 written out layer by layer over raw
// arrays (nn/dense.hpp), and the two Adam steps on the same parameter and optimiser-state
// tensors that the LibTorch path uses (docs/design.md, "The fused state learner").
//
// Why: a state iteration is about 19 MFLOP, but LibTorch spends it in ~900 small ATen calls
// (docs/benchmarks.md, "State"); here it is ~20 matrix products and a few loops.
// The maths is the LibTorch path's (compute_terms + apply), term by term; the sums run in
// another order, so results agree to rounding, not bit for bit (tests/fused_learner_test.cpp
// bounds the difference after K updates). Runs are still deterministic per seed.
//
// Where it applies (unsupported_reason() says why not): state observations, fp32, one critic
// (no TD3 twin) and no target-policy smoothing, and a CPU with AVX-512. Everything else
// (consolidated or separate, every routing, both torso updates, the four rules, soft targets,
// policy delay, critic weight decay) is handled.
#include <cstddef>
#include <cstdint>
#include <new>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "agent/actor_rules.hpp"
#include "nn/networks.hpp"

namespace cdacn::agent {

struct LearnerConfig;
struct TrainBatch;
struct UpdateStats;

// Eigen's kernels choose where their vectorised loops start from the data's alignment, so
// buffers at different addresses could sum in different orders: every buffer is 64-byte
// aligned, as LibTorch's tensors are, which makes the result independent of where it lives.
template <class T>
struct Aligned64 {
  using value_type = T;
  Aligned64() = default;
  template <class U>
  Aligned64(const Aligned64<U>&) {}
  T* allocate(std::size_t n) {
    return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t{64}));
  }
  void deallocate(T* p, std::size_t) { ::operator delete(p, std::align_val_t{64}); }
  bool operator==(const Aligned64&) const { return true; }
};
using Buffer = std::vector<float, Aligned64<float>>;

class FusedLearner {
 public:
  // "" when the fused learner can run this configuration, else why not (one phrase).
  static std::string unsupported_reason(const nn::NetConfig& net, const LearnerConfig& cfg);

  // Works on the given networks and optimisers in place: their parameters and Adam states are
  // the training state (checkpoints, target copies and acting see every step).
  FusedLearner(nn::ActorCriticImpl& online, nn::ActorCriticImpl& target,
               torch::optim::Adam& actor_opt, torch::optim::Adam& critic_opt,
               const nn::NetConfig& net, const LearnerConfig& cfg, bool torso_in_both);

  // Steps 4-7 on one minibatch; with_actor false: the critic's step only (TD3's delay).
  UpdateStats update(const TrainBatch& batch, bool with_actor);

  // A linear layer's parameters (torch::nn::Linear's weight [out x in] and bias [out]).
  struct Dense {
    torch::Tensor weight, bias;
    std::int64_t in = 0, out = 0;
  };
  // One network's layers, in forward order (torso layers are linear + leaky ReLU).
  struct Layers {
    std::vector<Dense> torso, critic_torso;  // critic_torso empty when consolidated
    Dense actor1, actor2, critic1, critic2;
  };
  // The activations of one forward pass through a stack of layers: each layer's
  // pre-activation z and output h, and (critic heads) the concatenated input [features, a].
  struct Pass {
    Buffer input;
    std::vector<Buffer> z, h;
  };
  // d loss / d parameter for each layer of Layers, in the order of all_layers().
  struct Gradients {
    std::vector<Buffer> weight, bias;
  };

 private:
  // An optimiser's parameter and where its two gradients are.
  struct AdamEntry {
    torch::Tensor param;
    const float* grad_actor;   // d L_A / d param (zero where L_A does not reach)
    const float* grad_critic;  // d L_C / d param (zero where L_C does not reach)
  };
  std::vector<AdamEntry> entries_of(torch::optim::Adam& opt);
  // One Adam step of `opt` on L_A's gradient (use_actor), L_C's, or their sum (both).
  void adam_step(torch::optim::Adam& opt, const std::vector<AdamEntry>& entries, bool use_actor,
                 bool use_critic);
  void size_buffers(std::int64_t rows);
  // Eq. (1): y = r + gamma (1 - terminated) Q-(s', pi-(s')), into y_.
  void critic_target(const float* next_obs, const float* reward, const float* terminated);
  // d L / d parameters of a torso, from d L / d features, into `grads`.
  void torso_backward(const std::vector<Dense>& layers, std::size_t first_index, const Pass& pass,
                      const float* obs, const float* d_features, Gradients& grads);

  nn::ActorCriticImpl& online_;
  nn::ActorCriticImpl& target_;
  torch::optim::Adam& actor_opt_;
  torch::optim::Adam& critic_opt_;
  ActorRule rule_;
  RuleGuards guards_;
  float gamma_;
  float action_l2_;  // agent.action_l2 (0: the thesis)
  bool consolidated_, torso_in_both_, actor_reaches_torso_, critic_reaches_torso_;
  float slope_;
  std::int64_t obs_dim_, features_, hidden_, actions_;
  Layers online_layers_, target_layers_;
  Gradients grad_actor_, grad_critic_;
  std::vector<AdamEntry> actor_entries_, critic_entries_;
  std::int64_t rows_ = 0;  // the batch size the buffers below are sized for
  Pass torso_, critic_torso_, actor_head_, critic_head_, critic_at_pi_;
  Pass target_torso_, target_critic_torso_, target_actor_, target_critic_;
  Buffer obs_, action_, next_obs_;  // the minibatch, copied to aligned memory
  Buffer y_, delta_c_, dq_da_, d_out_, d_hidden_, d_input_,
      d_critic_features_, d_actor_features_, grad_sum_;
};

}  // namespace cdacn::agent
