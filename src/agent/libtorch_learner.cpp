#include "agent/libtorch_learner.hpp"

#include <vector>

#include "agent/bf16_autocast.hpp"

namespace cdacn::agent {

namespace {

const std::vector<torch::Tensor>& params_of(torch::optim::Optimizer& opt) {
  return opt.param_groups().at(0).params();
}

// d(loss)/d(params), without touching .grad; keeps the graph when asked.
std::vector<torch::Tensor> gradients(const torch::Tensor& loss,
                                     const std::vector<torch::Tensor>& params, bool keep_graph) {
  return torch::autograd::grad({loss}, params, /*grad_outputs=*/{}, keep_graph,
                               /*create_graph=*/false, /*allow_unused=*/true);
}

void set_gradients(const std::vector<torch::Tensor>& params, std::vector<torch::Tensor> grads) {
  for (std::size_t i = 0; i < params.size(); ++i) {
    torch::Tensor p = params[i];
    // detach(): autograd may return a view, and zero_grad() detaches .grad in place, which a
    // view refuses. Undefined (unused parameter): Adam skips it.
    p.mutable_grad() = grads[i].defined() ? grads[i].detach() : torch::Tensor();
  }
}

}  // namespace

LibTorchLearner::LibTorchLearner(const LearnerParts& p)
    : UpdateBackend(p.cfg.rule),
      online_(p.online),
      target_(p.target),
      actor_opt_(p.actor_opt),
      critic_opt_(p.critic_opt),
      cfg_(p.cfg),
      noise_rng_(p.noise_rng),
      torso_in_both_(p.torso_in_both) {}

UpdateStats LibTorchLearner::update(const TrainBatch& batch, bool with_actor) {
  return step(compute_terms(batch, with_actor));
}

torch::Tensor LibTorchLearner::smoothing_noise(const torch::Tensor& like) {
  std::vector<float> noise(static_cast<std::size_t>(like.numel()));
  for (float& x : noise) x = static_cast<float>(cfg_.target_noise * noise_rng_.normal());
  return torch::from_blob(noise.data(), like.sizes(), torch::kFloat32).clone();
}

UpdateTerms LibTorchLearner::compute_terms(const TrainBatch& b, bool with_actor) {
  const Bf16Autocast precision(cfg_.precision == Precision::BF16);
  UpdateTerms t;
  t.y = critic_target(b);
  const Features f = online_.features(b.obs);  // one torso pass when consolidated
  critic_terms(f, b, t);
  if (with_actor) actor_terms(f, b, t);
  return t;
}

torch::Tensor LibTorchLearner::critic_target(const TrainBatch& b) {
  torch::Tensor y;
  {
    // Inference mode: no autograd bookkeeping at all for the target networks' forward pass.
    c10::InferenceMode inference;
    const Features next = target_.features(b.next_obs);
    torch::Tensor next_a = target_.pi(next.actor);
    if (cfg_.target_noise > 0)
      next_a = smoothed_target_action(next_a, smoothing_noise(next_a), cfg_.target_noise_clip);
    torch::Tensor next_q = target_.q(next.critic, next_a).to(torch::kFloat32);
    if (target_.twin())
      next_q = clipped_double_q(next_q, target_.q2(next.critic2, next_a).to(torch::kFloat32));
    y = agent::critic_target(b.reward, b.terminated, cfg_.gamma, next_q);
  }
  return y.clone();  // an ordinary tensor: inference tensors must not enter the autograd graph
}

void LibTorchLearner::critic_terms(const Features& f, const TrainBatch& b, UpdateTerms& t) {
  // Terms are fp32 in either precision (.to() is a no-op in fp32).
  t.q_a = online_.q(f.critic, b.action).to(torch::kFloat32);
  t.delta_c = t.y - t.q_a;
  t.critic_loss = 0.5 * t.delta_c.pow(2).mean();
  if (online_.twin()) {
    t.q2_a = online_.q2(f.critic2, b.action).to(torch::kFloat32);
    t.delta_c2 = t.y - t.q2_a;
    t.critic_loss = t.critic_loss + 0.5 * t.delta_c2.pow(2).mean();
  }
}

void LibTorchLearner::actor_terms(const Features& f, const TrainBatch& b, UpdateTerms& t) {
  t.pi = online_.pi(f.actor).to(torch::kFloat32);
  // Q(s, pi(s)) and dQ/da at a = pi(s), as the rule needs them: the critic evaluated at the
  // policy's action, with no gradient into any parameter (deltaA is a constant in step 6).
  RuleInputs in;
  in.a = b.action;
  in.pi = t.pi.detach();
  in.q_a = t.q_a.detach();
  in.delta_c = t.delta_c.detach();
  const torch::Tensor critic_features = f.critic.detach();
  if (takes_action_gradient()) {
    const torch::Tensor pi_in = in.pi.clone().requires_grad_(true);
    const torch::Tensor q_pi = online_.q(critic_features, pi_in);
    in.dq_da = torch::autograd::grad({q_pi.sum()}, {pi_in})[0];
    in.q_pi = q_pi.detach().to(torch::kFloat32);
  } else if (evaluates_q_at_pi()) {
    torch::NoGradGuard no_grad;
    in.q_pi = online_.q(critic_features, in.pi).to(torch::kFloat32);
  }
  t.delta_a = actor_direction(cfg_.rule, in, cfg_.guards);  // eq. (2)-(5)
  t.actor_loss = target_shift_loss(t.pi, t.delta_a);
  if (cfg_.action_l2 > 0) t.actor_loss = t.actor_loss + action_penalty(t.pi, cfg_.action_l2);
  t.q_pi = in.q_pi;
  t.dq_da = in.dq_da;
}

void LibTorchLearner::step_separately(const UpdateTerms& t) {
  const auto& kappa = params_of(actor_opt_);
  const auto& theta = params_of(critic_opt_);
  // Both gradients at the same parameters; the shared torso's graph is kept for the second.
  auto actor_grads = gradients(t.actor_loss, kappa, /*keep_graph=*/true);
  auto critic_grads = gradients(t.critic_loss, theta, /*keep_graph=*/false);
  set_gradients(kappa, std::move(actor_grads));
  actor_opt_.step();  // step 6: kappa, with dL_A
  set_gradients(theta, std::move(critic_grads));
  critic_opt_.step();  // step 7: theta, with dL_C
}

UpdateStats LibTorchLearner::step(const UpdateTerms& t) {
  const bool with_actor = t.actor_loss.defined();
  actor_opt_.zero_grad();
  critic_opt_.zero_grad();
  if (with_actor && torso_in_both_) {
    step_separately(t);
  } else {
    // No parameter is trained by both losses here (each is in one optimiser and receives only
    // its own loss's gradient), or in Summed mode the shared torso takes their sum: one backward.
    (with_actor ? t.critic_loss + t.actor_loss : t.critic_loss).backward();
    if (with_actor) actor_opt_.step();
    critic_opt_.step();
  }
  UpdateStats s;
  s.critic_loss = t.critic_loss.item<double>();
  s.mean_q = t.q_a.detach().mean().item<double>();
  s.actor_updated = with_actor;
  if (with_actor) {
    s.actor_loss = t.actor_loss.item<double>();
    s.active_fraction = (t.delta_a != 0).any(1).to(torch::kFloat32).mean().item<double>();
    s.better_sample_fraction = better_sample_share(t.q_a.detach(), t.q_pi);
  }
  return s;
}

}  // namespace cdacn::agent
