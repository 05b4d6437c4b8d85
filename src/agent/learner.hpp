#pragma once
// The learner of Algorithm 2 (thesis section VII, steps 4-8; docs/design.md): one update of
// critic and actor from a replayed minibatch, and the hard target copy.
//
// The baselines are switches of the same learner, as Stable-Baselines3 makes DDPG a TD3 with
// switches off (docs/baselines.md):
//   DDPG (Lillicrap et al. 2015) = rule G + soft target updates (tau);
//   TD3 (Fujimoto et al. 2018)   = DDPG + twin critics with the clipped double-Q target +
//                                  target-policy smoothing noise + delayed policy updates.
// With every switch off this is exactly the thesis's learner.
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <string_view>

#include <torch/torch.h>

#include "agent/actor_rules.hpp"
#include "agent/torso_update.hpp"
#include "core/names.hpp"
#include "core/rng.hpp"
#include "nn/networks.hpp"

namespace cdacn::agent {

// Arithmetic of the conv and linear layers: FP32 (the thesis), or BF16: bfloat16 under CPU
// autocast, forward and backward, on every pass (update, act, evaluation). Parameters, Adam
// state, the TD target and the losses stay fp32. bfloat16 keeps 8 significant bits, so BF16
// results are not the thesis's (docs/benchmarks.md, "bf16").
enum class Precision { FP32, BF16 };
const Names<Precision>& precision_names();  // "fp32", "bf16"
inline std::string to_string(Precision p) { return precision_names().name(p); }

// Which update backend runs Learner::update (agent/update_backend.hpp): LibTorch's autograd
// (agent/libtorch_learner.hpp, every configuration), or the fused learner
// (agent/fused_learner.hpp: state or pixel networks, fp32, one critic; the same maths to
// rounding, faster). Auto: the fused one wherever it applies.
enum class Implementation { Auto, LibTorch, Fused };
const Names<Implementation>& implementation_names();  // "auto", "libtorch", "fused"
inline std::string to_string(Implementation i) { return implementation_names().name(i); }

struct LearnerConfig {
  double gamma = 0.95;
  double actor_lr = 2.5e-5;   // beta
  double critic_lr = 2.5e-5;  // alpha
  ActorRule rule = ActorRule::Gradient;
  RuleGuards guards{};
  TorsoUpdate torso_update = TorsoUpdate::TwoAdam;
  std::int64_t target_period = 512;  // C: hard target copy every C iterations (0: none)
  // Baseline switches (all off: the thesis). Twin critics are a network setting
  // (NetConfig::critics).
  double tau = 0;                  // > 0: soft target update after every policy update
  std::int64_t policy_delay = 1;   // actor (and soft target) update every d-th critic update
  double target_noise = 0;         // std of the target-policy smoothing noise (0: none)
  double target_noise_clip = 0.5;  // the noise is clipped to [-c, c]
  double critic_weight_decay = 0;  // L2 penalty on the critic's parameters (Adam weight_decay)
  double action_l2 = 0;            // > 0: step 6's loss gains action_penalty (not in the thesis)
  std::uint64_t seed = 0;          // of the smoothing noise
  Precision precision = Precision::FP32;
  Implementation implementation = Implementation::Auto;
};

// The implementation a Learner built from (net, cfg) runs: `auto` becomes fused where the fused
// learner applies (FusedLearner::unsupported_reason) and LibTorch elsewhere; an explicit choice
// is returned as given (the Learner refuses `fused` where it cannot run). The network's sizes
// do not enter. Defined beside the backend table (agent/update_backend.cpp).
Implementation resolved_implementation(const nn::NetConfig& net, const LearnerConfig& cfg);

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
  // Share of samples with Q(s, a) > Q(s, pi(s)) (agent::better_sample_share): what H's sample
  // term takes. NaN where Q(s, pi) is not evaluated: TD, and the delayed steps.
  double better_sample_fraction = std::numeric_limits<double>::quiet_NaN();
  bool actor_updated = false;  // false on the delayed steps (actor_loss, active_fraction 0)
};

// Eq. (1): the critic's target r + gamma * Q-(s', pi-(s')), without bootstrap at terminals.
torch::Tensor critic_target(const torch::Tensor& reward, const torch::Tensor& terminated,
                            double gamma, const torch::Tensor& next_q);

// TD3's clipped double-Q: the elementwise minimum of the two target critics.
torch::Tensor clipped_double_q(const torch::Tensor& q1, const torch::Tensor& q2);

// TD3's target-policy smoothing: clip(pi'(s') + clip(noise, -c, c), -1, 1).
torch::Tensor smoothed_target_action(const torch::Tensor& target_pi, const torch::Tensor& noise,
                                     double clip);

// Whether update number `n` (1-based) also updates the actor: every d-th (TD3's delay).
bool policy_update_due(std::int64_t n, std::int64_t delay);

// Algorithm 2 step 6: L_A = 1/2 ||pi - stopgrad(pi + deltaA)||^2, mean over the batch. Its gradient
// with respect to pi is -deltaA / B: descending it moves pi along deltaA.
torch::Tensor target_shift_loss(const torch::Tensor& pi, const torch::Tensor& delta_a);
// c/2 ||pi(s)||^2, mean over the batch: added to step 6's loss with agent.action_l2 = c, it
// pulls a tanh actor back from its bound (the action L2 term of HER's DDPG, Andrychowicz et al.
// 2017). Its gradient adds c pi to the actor's error, so deltaA becomes deltaA - c pi.
torch::Tensor action_penalty(const torch::Tensor& pi, double coefficient);

// Every quantity of one LibTorch update, with the autograd graph of both losses (Algorithm 2
// steps 4-6; LibTorchLearner::compute_terms). q2_a and delta_c2 only with twin critics; pi,
// delta_a and actor_loss only with the actor's step; q_pi (Q(s, pi(s))) and dq_da (dQ/da at
// a = pi(s)) only for the rules that read them (needs_q_at_pi, needs_action_gradient).
struct UpdateTerms {
  torch::Tensor y, q_a, q2_a, pi, q_pi, dq_da, delta_c, delta_c2, delta_a, critic_loss, actor_loss;
};

class UpdateBackend;
struct LearnerParts;

// The learner keeps the networks, the two Adam optimisers with their state, and the
// bookkeeping (the update count, the soft target step, TD3's noise stream, acting). The update
// itself, steps 4-7 on one minibatch, is its UpdateBackend's (agent/update_backend.hpp),
// chosen once when it is built.
class Learner {
 public:
  // Error for a bad setting, or for Implementation::Fused where the fused learner cannot run.
  Learner(const nn::NetConfig& net, const LearnerConfig& cfg);
  ~Learner();
  // The backend holds references to this learner's networks and optimisers.
  Learner(const Learner&) = delete;
  Learner& operator=(const Learner&) = delete;

  // LibTorch's update in two halves, whichever backend update() runs (tests take gradients of
  // the terms; a fused learner's parameters and optimisers are the same objects).
  // compute_terms: steps 4-6's quantities (LibTorchLearner::compute_terms).
  using Terms = UpdateTerms;
  Terms compute_terms(const TrainBatch& batch, bool with_actor = true);
  // apply: steps 6 and 7 from computed terms (with_actor: terms with an actor loss): both
  // gradients are taken at the same parameters, then the actor's Adam steps kappa along deltaA
  // (step 6) and the critic's Adam steps theta on 1/2 deltaC^2 (step 7). A shared torso gets one
  // step from each under TorsoUpdate::TwoAdam. Then the bookkeeping, as after update().
  UpdateStats apply(const Terms& terms);

  // Whether the next update also updates the actor (every one, or every d-th with a delay).
  bool actor_update_due() const;
  // Steps 4-7 on one minibatch by the backend, then the bookkeeping: the update count, and a
  // soft target update (tau > 0) after an actor step.
  UpdateStats update(const TrainBatch& batch);
  // The backend update() runs (never Auto), and whether it is the fused learner.
  Implementation implementation() const;
  bool fused() const { return implementation() == Implementation::Fused; }

  // Whether the shared torso is in both optimisers (shared_torso_in_both_optimizers).
  bool torso_in_both_optimizers() const { return torso_in_both_; }

  // Algorithm 2 step 8: theta- <- theta, kappa- <- kappa (hard copy into separate storage).
  void sync_target();
  // theta- <- tau theta + (1 - tau) theta- (every parameter of both networks).
  void soft_update_target(double tau);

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
  void set_updates(std::int64_t n) { updates_ = n; }  // checkpoint restore
  Rng& noise_rng() { return noise_rng_; }

 private:
  // What a backend works on: this learner's networks, optimisers, settings and noise stream.
  LearnerParts parts();
  // The bookkeeping after steps 6-7, whichever code ran them (update and apply).
  UpdateStats finish_update(const UpdateStats& stats);

  LearnerConfig cfg_;
  bool torso_in_both_ = false;
  nn::ActorCritic online_;
  nn::ActorCritic target_;
  torch::optim::Adam actor_opt_;
  torch::optim::Adam critic_opt_;
  std::int64_t updates_ = 0;
  Rng noise_rng_;
  std::unique_ptr<UpdateBackend> backend_;  // make_update_backend's choice
};

}  // namespace cdacn::agent
