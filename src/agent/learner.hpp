#pragma once
// The learner of Algorithm 2 (thesis section VII, SPEC section 1, steps 4-8): one update of
// critic and actor from a replayed minibatch, and the hard target copy.
#include <cstdint>

#include <torch/torch.h>

#include "agent/actor_rules.hpp"
#include "nn/networks.hpp"

namespace cdacn::agent {

struct LearnerConfig {
  double gamma = 0.95;
  double actor_lr = 2.5e-5;   // beta
  double critic_lr = 2.5e-5;  // alpha
  ActorRule rule = ActorRule::Gradient;
  RuleGuards guards{};
};

// A minibatch as tensors: obs/next_obs [B, ...] (uint8 frames or float state), action [B, N],
// reward [B, 1], terminated [B, 1] (1: terminal, no bootstrap; a truncation is 0).
struct TrainBatch {
  torch::Tensor obs, action, reward, next_obs, terminated;
};

struct UpdateStats {
  double critic_loss = 0;      // mean of 1/2 deltaC^2
  double actor_loss = 0;       // mean of 1/2 ||deltaA||^2 (the target-shift loss's value)
  double mean_q = 0;           // mean Q(s, a) of the replayed pairs
  double active_fraction = 0;  // share of samples whose deltaA is not zero
};

// Eq. (1): the critic's target r + gamma * Q-(s', pi-(s')), without bootstrap at terminals.
torch::Tensor critic_target(const torch::Tensor& reward, const torch::Tensor& terminated,
                            double gamma, const torch::Tensor& next_q);

// SPEC step 6: L_A = 1/2 ||pi - stopgrad(pi + deltaA)||^2, mean over the batch. Its gradient
// with respect to pi is -deltaA / B: descending it moves pi along deltaA.
torch::Tensor target_shift_loss(const torch::Tensor& pi, const torch::Tensor& delta_a);

class Learner {
 public:
  Learner(const nn::NetConfig& net, const LearnerConfig& cfg);

  // Every quantity of one update, with the autograd graph of both losses (SPEC steps 4-6).
  struct Terms {
    torch::Tensor y, q_a, pi, delta_c, delta_a, critic_loss, actor_loss;
  };
  Terms compute_terms(const TrainBatch& batch);

  // SPEC steps 4-7 on one minibatch: both gradients are taken at the same parameters, then
  // both optimisers step (the thesis writes the actor step first; with gradients computed
  // before either step the order does not matter).
  UpdateStats update(const TrainBatch& batch);

  // SPEC step 8: theta- <- theta, kappa- <- kappa (hard copy into separate storage).
  void sync_target();

  // Greedy action pi(s) and the critic's Q(s, pi(s)), in inference mode (no autograd).
  torch::Tensor act(const torch::Tensor& obs);
  struct Evaluation {
    torch::Tensor action, q;
  };
  Evaluation act_and_value(const torch::Tensor& obs);

  nn::ActorCritic& online() { return online_; }
  nn::ActorCritic& target() { return target_; }
  torch::optim::Adam& actor_optimizer() { return actor_opt_; }
  torch::optim::Adam& critic_optimizer() { return critic_opt_; }
  const LearnerConfig& config() const { return cfg_; }
  std::int64_t updates() const { return updates_; }

 private:
  LearnerConfig cfg_;
  nn::ActorCritic online_;
  nn::ActorCritic target_;
  torch::optim::Adam actor_opt_;
  torch::optim::Adam critic_opt_;
  std::int64_t updates_ = 0;
};

}  // namespace cdacn::agent
