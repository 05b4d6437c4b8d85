#include "agent/learner.hpp"

#include <cmath>
#include <vector>

#include "agent/bf16_autocast.hpp"
#include "agent/libtorch_learner.hpp"
#include "agent/update_backend.hpp"
#include "core/error.hpp"

namespace cdacn::agent {

const Names<Implementation>& implementation_names() {
  static const Names<Implementation> names("learner implementation",
                                           {{"auto", Implementation::Auto},
                                            {"libtorch", Implementation::LibTorch},
                                            {"fused", Implementation::Fused}});
  return names;
}

const Names<Precision>& precision_names() {
  static const Names<Precision> names("precision",
                                      {{"fp32", Precision::FP32}, {"bf16", Precision::BF16}});
  return names;
}

torch::Tensor critic_target(const torch::Tensor& reward, const torch::Tensor& terminated,
                            double gamma, const torch::Tensor& next_q) {
  return reward + gamma * (1.0 - terminated) * next_q;
}

torch::Tensor clipped_double_q(const torch::Tensor& q1, const torch::Tensor& q2) {
  return torch::min(q1, q2);
}

torch::Tensor smoothed_target_action(const torch::Tensor& target_pi, const torch::Tensor& noise,
                                     double clip) {
  return (target_pi + noise.clamp(-clip, clip)).clamp(-1.0, 1.0);
}

bool policy_update_due(std::int64_t n, std::int64_t delay) { return n % delay == 0; }

torch::Tensor target_shift_loss(const torch::Tensor& pi, const torch::Tensor& delta_a) {
  const torch::Tensor goal = (pi + delta_a).detach();
  return 0.5 * (pi - goal).pow(2).sum(1).mean();
}

torch::Tensor action_penalty(const torch::Tensor& pi, double coefficient) {
  return (0.5 * coefficient) * pi.pow(2).sum(1).mean();
}

namespace {
torch::optim::Adam make_adam(std::vector<torch::Tensor> params, double lr,
                             double weight_decay = 0) {
  if (!(lr > 0)) throw Error("learning rate must be > 0");
  if (!(weight_decay >= 0)) throw Error("weight decay must be >= 0");
  return torch::optim::Adam(std::move(params),
                            torch::optim::AdamOptions(lr).weight_decay(weight_decay));
}

// The actor's parameters kappa: its head, its own torso, and with two Adam updates the
// shared torso too (the critic's list already holds it).
std::vector<torch::Tensor> actor_parameters(nn::ActorCriticImpl& net, bool with_shared_torso) {
  std::vector<torch::Tensor> ps = net.actor_parameters();
  if (with_shared_torso)
    for (const auto& p : net.shared_torso_parameters()) ps.push_back(p);
  return ps;
}

}  // namespace

Learner::Learner(const nn::NetConfig& net, const LearnerConfig& cfg)
    : cfg_(cfg),
      torso_in_both_(shared_torso_in_both_optimizers(net, cfg.torso_update)),
      online_(net),
      target_(net),
      actor_opt_(make_adam(actor_parameters(*online_, torso_in_both_), cfg.actor_lr)),
      critic_opt_(make_adam(online_->critic_parameters(), cfg.critic_lr, cfg.critic_weight_decay)),
      noise_rng_(cfg.seed) {
  if (!(cfg.gamma >= 0 && cfg.gamma <= 1)) throw Error("gamma must be in [0, 1]");
  if (!(cfg.tau >= 0 && cfg.tau <= 1)) throw Error("tau must be in [0, 1]");
  if (cfg.policy_delay < 1) throw Error("policy delay must be >= 1");
  if (!(cfg.action_l2 >= 0) || !std::isfinite(cfg.action_l2))
    throw Error("action_l2 must be a finite number >= 0");
  if (!(cfg.target_noise >= 0) || !(cfg.target_noise_clip >= 0))
    throw Error("target noise and its clip must be >= 0");
  for (auto& p : target_->parameters()) p.set_requires_grad(false);
  sync_target();
  backend_ = make_update_backend(parts());  // the one place the backend is chosen
}

Learner::~Learner() = default;

LearnerParts Learner::parts() {
  return {*online_,          *target_, actor_opt_, critic_opt_,
          online_->config(), cfg_,     noise_rng_, torso_in_both_};
}

Implementation Learner::implementation() const { return backend_->implementation(); }

void Learner::sync_target() { target_->copy_from(*online_); }

void Learner::soft_update_target(double tau) { target_->blend_from(*online_, tau); }

Learner::Terms Learner::compute_terms(const TrainBatch& b, bool with_actor) {
  return LibTorchLearner(parts()).compute_terms(b, with_actor);
}

bool Learner::actor_update_due() const {
  return policy_update_due(updates_ + 1, cfg_.policy_delay);
}

UpdateStats Learner::update(const TrainBatch& b) {
  return finish_update(backend_->update(b, actor_update_due()));
}

UpdateStats Learner::apply(const Terms& t) {
  return finish_update(LibTorchLearner(parts()).step(t));
}

UpdateStats Learner::finish_update(const UpdateStats& stats) {
  ++updates_;
  if (stats.actor_updated && cfg_.tau > 0) soft_update_target(cfg_.tau);
  return stats;
}

torch::Tensor Learner::act(const torch::Tensor& obs) {
  c10::InferenceMode guard;
  const Bf16Autocast precision(cfg_.precision == Precision::BF16);
  return online_->act(obs).to(torch::kFloat32);  // the actor's path only
}

Learner::Evaluation Learner::act_and_value(const torch::Tensor& obs) {
  c10::InferenceMode guard;
  const Bf16Autocast precision(cfg_.precision == Precision::BF16);
  const auto f = online_->features(obs);
  const torch::Tensor a = online_->pi(f.actor).to(torch::kFloat32);
  return {a, online_->q(f.critic, a).to(torch::kFloat32)};
}

}  // namespace cdacn::agent
