#pragma once
// The fused learner: the update backend (agent/update_backend.hpp) that runs without autograd.
// The forward and backward passes of Algorithm 2 steps 4-7 are written out layer by layer over
// raw arrays (agent/fused_passes.hpp): linear layers through a table of dense kernels
// (nn/dense.hpp), a pixel torso's conv layers through oneDNN's primitives with the leaky ReLU
// fused in (nn/conv_stack.hpp); the two Adam steps update the same parameter and
// optimiser-state tensors that LibTorch's path uses (docs/design.md, "The fused learner").
//
// Why: a state iteration is about 19 MFLOP, but LibTorch spends it in ~900 small ATen calls
// (docs/benchmarks.md, "State"); here it is ~20 matrix products and a few loops. A pixel
// iteration is 4.8 GFLOP, but LibTorch's path adds reorders of every conv weight on every call,
// separate leaky ReLU passes, autograd and op-by-op Adam (docs/benchmarks.md, "The fused pixel
// learner").
// The maths is LibTorchLearner's, term by term, in steps named after its steps:
//   critic_target              step 4, eq. (1)                  LibTorchLearner::critic_target
//   critic_forward             step 5: Q(s, a), deltaC, L_C     LibTorchLearner::critic_terms
//   critic_backward            dL_C through the critic head     (autograd, in step)
//   actor_direction            rule inputs, deltaA (eq. 2-5)    LibTorchLearner::actor_terms
//   actor_loss_gradient,       step 6's loss, dL_A through      LibTorchLearner::actor_terms
//     actor_backward             tanh and the actor head          (its loss; autograd, in step)
//   torso_gradients            the torso update's cases         LibTorchLearner::step
//   adam_steps                 steps 6 and 7's Adam steps       LibTorchLearner::step
// The sums run in another order, so results agree to rounding, not bit for bit
// (tests/agent/fused_learner_test.cpp bounds the difference after K updates). Runs are still
// deterministic per seed.
//
// Where it applies (unsupported_reason() says why not): fp32, one critic (no TD3 twin) and no
// target-policy smoothing. Everything else (state or pixels, consolidated or separate, every
// routing, both torso updates, the four rules, soft targets, policy delay, critic weight decay,
// the action penalty) is handled, on every x86-64 CPU; `auto` picks it wherever it applies.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "agent/fused_passes.hpp"
#include "agent/update_backend.hpp"

namespace cdacn::agent {

class FusedLearner final : public UpdateBackend {
 public:
  // "" when the fused learner can run this configuration, else why not (one phrase).
  static std::string unsupported_reason(const nn::NetConfig& net, const LearnerConfig& cfg);
  // The dense kernels it runs for `net` (nn/dense.hpp): Eigen's AVX-512 ones for state networks
  // where they run, oneDNN's otherwise.
  static const nn::dense::Kernels& kernels_for(const nn::NetConfig& net);

  // Works on the learner's networks and optimisers in place: their parameters and Adam states
  // are the training state (checkpoints, target copies and acting see every step).
  explicit FusedLearner(const LearnerParts& parts);

  Implementation implementation() const override { return Implementation::Fused; }
  // Steps 4-7 on one minibatch; with_actor false: the critic's step only (TD3's delay).
  UpdateStats update(const TrainBatch& batch, bool with_actor) override;

 private:
  using Buffer = fused::Buffer;
  using Dense = fused::Dense;
  using Pass = fused::Pass;
  using Gradients = fused::Gradients;

  // An optimiser's parameter and where its two gradients are.
  struct AdamEntry {
    torch::Tensor param;
    const float* grad_actor;   // d L_A / d param (zero where L_A does not reach)
    const float* grad_critic;  // d L_C / d param (zero where L_C does not reach)
  };
  std::vector<AdamEntry> entries_of(torch::optim::Adam& opt);
  void size_buffers(std::int64_t rows);
  // The minibatch, checked and copied into aligned memory (obs_, action_, next_obs_, ...).
  void load_batch(const TrainBatch& batch);

  // The steps of update(), in order (see the table above).
  void critic_target();
  UpdateStats critic_forward();
  void critic_backward();
  torch::Tensor actor_direction(UpdateStats& stats);
  void action_gradient();
  void actor_loss_gradient(const float* delta_a, UpdateStats& stats);
  void actor_backward();
  void torso_gradients(bool with_actor);
  void adam_steps(bool with_actor);

  // The actor's (or shared) torso, or the critic's (critic), of `l` on the minibatch's
  // observations: `obs` for state, `frames` for pixels.
  const float* torso_forward(const fused::Layers& l, bool critic, const Buffer& obs,
                             const torch::Tensor& frames, Pass& pass);
  // d L / d parameters of an online torso (the critic's, or the actor's or shared one), from
  // d L / d features, into `grads`.
  void torso_backward(bool critic, const Pass& pass, const float* d_features, Gradients& grads);
  // One Adam step of `opt` on L_A's gradient (use_actor), L_C's, or their sum (both).
  void adam_step(torch::optim::Adam& opt, const std::vector<AdamEntry>& entries, bool use_actor,
                 bool use_critic);

  nn::ActorCriticImpl& online_;
  nn::ActorCriticImpl& target_;
  torch::optim::Adam& actor_opt_;
  torch::optim::Adam& critic_opt_;
  const nn::dense::Kernels& k_;
  ActorRule rule_;
  RuleGuards guards_;
  float gamma_;
  float action_l2_;  // agent.action_l2 (0: the thesis)
  bool pixels_, consolidated_, torso_in_both_, actor_reaches_torso_, critic_reaches_torso_;
  float slope_;
  std::int64_t obs_dim_, features_, hidden_, actions_;
  fused::Layers online_layers_, target_layers_;
  Gradients grad_actor_, grad_critic_;
  std::vector<AdamEntry> actor_entries_, critic_entries_;
  std::int64_t rows_ = 0;  // the batch size the buffers below are sized for
  float inv_rows_ = 0;     // 0.5 / rows: d(0.5 mean(x^2))/dx = 2x * inv_rows_
  Pass torso_, critic_torso_, actor_head_, critic_head_, critic_at_pi_;
  Pass target_torso_, target_critic_torso_, target_actor_, target_critic_;
  Buffer obs_, action_, next_obs_, reward_, terminated_;  // the minibatch, in aligned memory
  torch::Tensor frames_, next_frames_;     // pixels: the minibatch's uint8 frames, contiguous
  std::vector<std::int64_t> frame_sizes_;  // pixels: [frames, 84, 84]
  const float* f_actor_ = nullptr;         // the online torso's features for the actor ...
  const float* f_critic_ = nullptr;        // ... and for the critic (the same when consolidated)
  Buffer y_, delta_c_, dq_da_, d_out_, d_hidden_, d_input_, d_critic_features_, d_actor_features_,
      grad_sum_;
};

}  // namespace cdacn::agent
