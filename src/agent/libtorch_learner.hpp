#pragma once
// Learner::update with LibTorch's autograd: the update backend for every configuration
// (pixels, bf16, TD3's twin critics and smoothing noise included). Its steps, each beside its
// twin in the fused learner (agent/fused_learner.hpp):
//   critic_target  step 4, eq. (1)                     FusedLearner::critic_target
//   critic_terms   step 5: Q(s, a), deltaC, L_C        FusedLearner::critic_forward_backward
//   actor_terms    rule inputs, deltaA (eq. 2-5), L_A  FusedLearner::actor_direction_and_loss
//   step           steps 6-7: gradients, both Adams    FusedLearner::torso_gradients, adam_steps
// (autograd takes the backward passes that the fused learner writes out by hand).
#include <string>

#include <torch/torch.h>

#include "agent/update_backend.hpp"

namespace cdacn::agent {

class LibTorchLearner final : public UpdateBackend {
 public:
  // It runs every configuration.
  static std::string unsupported_reason(const nn::NetConfig&, const LearnerConfig&) { return ""; }

  // Holds only references into the learner: making one is free.
  explicit LibTorchLearner(const LearnerParts& parts);

  Implementation implementation() const override { return Implementation::LibTorch; }
  // step(compute_terms(batch, with_actor)).
  UpdateStats update(const TrainBatch& batch, bool with_actor) override;

  // Every quantity of steps 4-6, with the autograd graph of both losses (UpdateTerms).
  UpdateTerms compute_terms(const TrainBatch& batch, bool with_actor);
  // Steps 6 and 7 from computed terms: both gradients at the same parameters, then the actor's
  // Adam (if the terms hold an actor loss) and the critic's. Returns the update's statistics.
  UpdateStats step(const UpdateTerms& terms);

 private:
  using Features = nn::ActorCriticImpl::Features;
  // Step 4, eq. (1): y = r + gamma Q-(s', pi-(s')) from the target networks, without autograd;
  // for TD3 with the smoothed target action and the smaller of the two target critics.
  torch::Tensor critic_target(const TrainBatch& batch);
  // Step 5: Q(s, a), deltaC = y - Q(s, a) and L_C = mean 1/2 deltaC^2 (both critics' with TD3).
  void critic_terms(const Features& f, const TrainBatch& batch, UpdateTerms& t);
  // pi(s), the rule's inputs (Q(s, pi) and dQ/da at pi as the rule needs them), deltaA, and
  // step 6's loss L_A = 1/2 ||pi - stopgrad(pi + deltaA)||^2 (+ the action penalty).
  void actor_terms(const Features& f, const TrainBatch& batch, UpdateTerms& t);
  // Steps 6 and 7 as two updates: each loss's gradient over its own optimiser's parameters
  // (a shared torso's two gradients are taken one after the other), then each Adam steps.
  void step_separately(const UpdateTerms& t);
  torch::Tensor smoothing_noise(const torch::Tensor& like);

  nn::ActorCriticImpl& online_;
  nn::ActorCriticImpl& target_;
  torch::optim::Adam& actor_opt_;
  torch::optim::Adam& critic_opt_;
  const LearnerConfig& cfg_;
  Rng& noise_rng_;
  bool torso_in_both_;
};

}  // namespace cdacn::agent
