#include "agent/learner.hpp"

#include "core/error.hpp"

namespace cdacn::agent {

torch::Tensor critic_target(const torch::Tensor& reward, const torch::Tensor& terminated,
                            double gamma, const torch::Tensor& next_q) {
  return reward + gamma * (1.0 - terminated) * next_q;
}

torch::Tensor target_shift_loss(const torch::Tensor& pi, const torch::Tensor& delta_a) {
  const torch::Tensor goal = (pi + delta_a).detach();
  return 0.5 * (pi - goal).pow(2).sum(1).mean();
}

namespace {
torch::optim::Adam make_adam(std::vector<torch::Tensor> params, double lr) {
  if (!(lr > 0)) throw Error("learning rate must be > 0");
  return torch::optim::Adam(std::move(params), torch::optim::AdamOptions(lr));
}
}  // namespace

Learner::Learner(const nn::NetConfig& net, const LearnerConfig& cfg)
    : cfg_(cfg),
      online_(net),
      target_(net),
      actor_opt_(make_adam(online_->actor_parameters(), cfg.actor_lr)),
      critic_opt_(make_adam(online_->critic_parameters(), cfg.critic_lr)) {
  if (!(cfg.gamma >= 0 && cfg.gamma <= 1)) throw Error("gamma must be in [0, 1]");
  for (auto& p : target_->parameters()) p.set_requires_grad(false);
  sync_target();
}

void Learner::sync_target() { target_->copy_from(*online_); }

Learner::Terms Learner::compute_terms(const TrainBatch& b) {
  Terms t;
  // Eq. (1) target from the frozen copies: y = r + gamma Q-(s', pi-(s')).
  {
    torch::NoGradGuard no_grad;
    const auto next = target_->features(b.next_obs);
    t.y = critic_target(b.reward, b.terminated, cfg_.gamma,
                        target_->q(next.critic, target_->pi(next.actor)));
  }

  const auto f = online_->features(b.obs);  // one torso pass when consolidated
  t.q_a = online_->q(f.critic, b.action);
  t.pi = online_->pi(f.actor);
  t.delta_c = t.y - t.q_a;

  // Q(s, pi(s)) and dQ/da at a = pi(s): the critic evaluated at the policy's action, with no
  // gradient into any parameter (deltaA is a constant, SPEC step 6).
  RuleInputs in;
  in.a = b.action;
  in.pi = t.pi.detach();
  in.q_a = t.q_a.detach();
  in.delta_c = t.delta_c.detach();
  const torch::Tensor critic_features = f.critic.detach();
  if (needs_action_gradient(cfg_.rule)) {
    const torch::Tensor pi_in = in.pi.clone().requires_grad_(true);
    const torch::Tensor q_pi = online_->q(critic_features, pi_in);
    in.dq_da = torch::autograd::grad({q_pi.sum()}, {pi_in})[0];
    in.q_pi = q_pi.detach();
  } else {
    torch::NoGradGuard no_grad;
    in.q_pi = online_->q(critic_features, in.pi);
  }
  t.delta_a = actor_direction(cfg_.rule, in, cfg_.guards);
  t.critic_loss = 0.5 * t.delta_c.pow(2).mean();
  t.actor_loss = target_shift_loss(t.pi, t.delta_a);
  return t;
}

UpdateStats Learner::update(const TrainBatch& b) {
  const Terms t = compute_terms(b);
  actor_opt_.zero_grad();
  critic_opt_.zero_grad();
  (t.critic_loss + t.actor_loss).backward();
  actor_opt_.step();
  critic_opt_.step();
  ++updates_;

  UpdateStats s;
  s.critic_loss = t.critic_loss.item<double>();
  s.actor_loss = t.actor_loss.item<double>();
  s.mean_q = t.q_a.detach().mean().item<double>();
  s.active_fraction = (t.delta_a != 0).any(1).to(torch::kFloat32).mean().item<double>();
  return s;
}

torch::Tensor Learner::act(const torch::Tensor& obs) {
  c10::InferenceMode guard;
  return online_->act(obs);
}

Learner::Evaluation Learner::act_and_value(const torch::Tensor& obs) {
  c10::InferenceMode guard;
  const auto f = online_->features(obs);
  const torch::Tensor a = online_->pi(f.actor);
  return {a, online_->q(f.critic, a)};
}

}  // namespace cdacn::agent
