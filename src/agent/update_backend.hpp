#pragma once
// The update of Algorithm 2 (steps 4-7 on one minibatch, with or without the actor's step) as
// an interface, with one implementation per way of computing it (docs/design.md, "Learner
// backends"):
//   LibTorchLearner (agent/libtorch_learner.hpp): LibTorch's autograd, every configuration;
//   FusedLearner (agent/fused_learner.hpp): state networks written out layer by layer.
// A backend works in place on the Learner's networks and Adam optimisers (LearnerParts), so
// checkpoints, target copies and acting see every step whichever backend ran it; the update
// count and the soft target step stay the Learner's. make_update_backend picks the backend,
// once, from the table in update_backend.cpp.
#include <memory>
#include <string>

#include "agent/learner.hpp"

namespace cdacn::agent {

// What a backend works on: references into one Learner, which outlives its backend.
struct LearnerParts {
  nn::ActorCriticImpl& online;
  nn::ActorCriticImpl& target;
  torch::optim::Adam& actor_opt;   // over kappa
  torch::optim::Adam& critic_opt;  // over theta
  const nn::NetConfig& net;
  const LearnerConfig& cfg;
  Rng& noise_rng;      // TD3's target-policy smoothing noise
  bool torso_in_both;  // shared_torso_in_both_optimizers(net, cfg.torso_update)
};

class UpdateBackend {
 public:
  virtual ~UpdateBackend() = default;
  UpdateBackend(const UpdateBackend&) = delete;
  UpdateBackend& operator=(const UpdateBackend&) = delete;

  // Which Implementation this is (never Auto).
  virtual Implementation implementation() const = 0;
  // Steps 4-7 on one minibatch at the current parameters: eq. (1)'s target, deltaC, and the
  // critic's Adam step on 1/2 deltaC^2; with_actor also deltaA (eq. 2-5) and the actor's Adam
  // step along it (false: TD3's delayed steps). Returns the update's statistics.
  virtual UpdateStats update(const TrainBatch& batch, bool with_actor) = 0;

  // What step 6 evaluates besides deltaC for this backend's rule, from the rule's own flags
  // (agent/actor_rules.hpp): every backend branches on these and on nothing else.
  bool evaluates_q_at_pi() const { return q_at_pi_; }
  bool takes_action_gradient() const { return action_gradient_; }

 protected:
  explicit UpdateBackend(ActorRule rule)
      : q_at_pi_(needs_q_at_pi(rule)), action_gradient_(needs_action_gradient(rule)) {}

 private:
  bool q_at_pi_, action_gradient_;
};

// The backend for (parts.net, parts.cfg): resolved_implementation's choice. Error "learner
// implementation 'fused' cannot run <why> (use auto or libtorch)" for an explicit choice whose
// backend cannot run the configuration.
std::unique_ptr<UpdateBackend> make_update_backend(const LearnerParts& parts);

}  // namespace cdacn::agent
