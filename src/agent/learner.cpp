#include "agent/learner.hpp"

#include <ATen/autocast_mode.h>

#include <cmath>

#include "agent/fused_learner.hpp"
#include "core/error.hpp"

namespace cdacn::agent {

const Names<TorsoUpdate>& torso_update_names() {
  static const Names<TorsoUpdate> names(
      "torso update", {{"two-adam", TorsoUpdate::TwoAdam}, {"summed", TorsoUpdate::Summed}});
  return names;
}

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

Implementation resolved_implementation(const nn::NetConfig& net, const LearnerConfig& cfg) {
  if (cfg.implementation != Implementation::Auto) return cfg.implementation;
  return FusedLearner::unsupported_reason(net, cfg).empty() ? Implementation::Fused
                                                            : Implementation::LibTorch;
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
// CPU autocast to bfloat16 for the scope (what `with torch.autocast("cpu")` does in Python);
// does nothing when off.
class Bf16Autocast {
 public:
  explicit Bf16Autocast(bool on) : on_(on) {
    if (!on_) return;
    was_enabled_ = at::autocast::is_cpu_enabled();
    at::autocast::set_cpu_enabled(true);
    at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
    at::autocast::increment_nesting();
  }
  ~Bf16Autocast() {
    if (!on_) return;
    if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
    at::autocast::set_cpu_enabled(was_enabled_);
  }
  Bf16Autocast(const Bf16Autocast&) = delete;
  Bf16Autocast& operator=(const Bf16Autocast&) = delete;

 private:
  bool on_, was_enabled_ = false;
};

torch::optim::Adam make_adam(std::vector<torch::Tensor> params, double lr,
                             double weight_decay = 0) {
  if (!(lr > 0)) throw Error("learning rate must be > 0");
  if (!(weight_decay >= 0)) throw Error("weight decay must be >= 0");
  return torch::optim::Adam(std::move(params),
                            torch::optim::AdamOptions(lr).weight_decay(weight_decay));
}

bool shares_torso_between_losses(const nn::NetConfig& net, const LearnerConfig& cfg) {
  return cfg.torso_update == TorsoUpdate::TwoAdam && net.consolidated &&
         net.routing == nn::TorsoRouting::Both;
}

// The actor's parameters kappa: its head, its own torso, and with two Adam updates the
// shared torso too (the critic's list already holds it).
std::vector<torch::Tensor> actor_parameters(nn::ActorCriticImpl& net, bool with_shared_torso) {
  std::vector<torch::Tensor> ps = net.actor_parameters();
  if (with_shared_torso)
    for (const auto& p : net.shared_torso_parameters()) ps.push_back(p);
  return ps;
}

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

Learner::Learner(const nn::NetConfig& net, const LearnerConfig& cfg)
    : cfg_(cfg),
      torso_in_both_(shares_torso_between_losses(net, cfg)),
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
  if (resolved_implementation(net, cfg) != Implementation::Fused) return;
  const std::string why = FusedLearner::unsupported_reason(net, cfg);
  if (!why.empty())
    throw Error("learner implementation 'fused' cannot run " + why + " (use auto or libtorch)");
  fused_ = std::make_unique<FusedLearner>(*online_, *target_, actor_opt_, critic_opt_, net, cfg,
                                          torso_in_both_);
}

Learner::~Learner() = default;

void Learner::sync_target() { target_->copy_from(*online_); }

void Learner::soft_update_target(double tau) { target_->blend_from(*online_, tau); }

torch::Tensor Learner::smoothing_noise(const torch::Tensor& like) {
  std::vector<float> noise(static_cast<std::size_t>(like.numel()));
  for (float& x : noise) x = static_cast<float>(cfg_.target_noise * noise_rng_.normal());
  return torch::from_blob(noise.data(), like.sizes(), torch::kFloat32).clone();
}

Learner::Terms Learner::compute_terms(const TrainBatch& b, bool with_actor) {
  const Bf16Autocast precision(cfg_.precision == Precision::BF16);
  Terms t;
  // Eq. (1) target from the frozen copies: y = r + gamma Q-(s', pi-(s')); for TD3 the target
  // action is smoothed and Q- is the smaller of the two target critics.
  {
    // Inference mode: no autograd bookkeeping at all for the target networks' forward pass.
    c10::InferenceMode inference;
    const auto next = target_->features(b.next_obs);
    torch::Tensor next_a = target_->pi(next.actor);
    if (cfg_.target_noise > 0)
      next_a = smoothed_target_action(next_a, smoothing_noise(next_a), cfg_.target_noise_clip);
    torch::Tensor next_q = target_->q(next.critic, next_a).to(torch::kFloat32);
    if (target_->twin())
      next_q = clipped_double_q(next_q, target_->q2(next.critic2, next_a).to(torch::kFloat32));
    t.y = critic_target(b.reward, b.terminated, cfg_.gamma, next_q);
  }
  t.y = t.y.clone();  // an ordinary tensor: inference tensors must not enter the autograd graph

  const auto f = online_->features(b.obs);  // one torso pass when consolidated
  // Terms are fp32 in either precision (.to() is a no-op in fp32).
  t.q_a = online_->q(f.critic, b.action).to(torch::kFloat32);
  t.delta_c = t.y - t.q_a;
  t.critic_loss = 0.5 * t.delta_c.pow(2).mean();
  if (online_->twin()) {
    t.q2_a = online_->q2(f.critic2, b.action).to(torch::kFloat32);
    t.delta_c2 = t.y - t.q2_a;
    t.critic_loss = t.critic_loss + 0.5 * t.delta_c2.pow(2).mean();
  }
  if (!with_actor) return t;
  t.pi = online_->pi(f.actor).to(torch::kFloat32);

  // Q(s, pi(s)) and dQ/da at a = pi(s): the critic evaluated at the policy's action, with no
  // gradient into any parameter (deltaA is a constant in step 6).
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
    in.q_pi = q_pi.detach().to(torch::kFloat32);
  } else {
    torch::NoGradGuard no_grad;
    in.q_pi = online_->q(critic_features, in.pi).to(torch::kFloat32);
  }
  t.delta_a = actor_direction(cfg_.rule, in, cfg_.guards);
  t.actor_loss = target_shift_loss(t.pi, t.delta_a);
  if (cfg_.action_l2 > 0) t.actor_loss = t.actor_loss + action_penalty(t.pi, cfg_.action_l2);
  t.q_pi = in.q_pi;
  t.dq_da = in.dq_da;
  return t;
}

void Learner::step_separately(const Terms& t) {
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

bool Learner::actor_update_due() const {
  return policy_update_due(updates_ + 1, cfg_.policy_delay);
}

UpdateStats Learner::update(const TrainBatch& b) {
  if (!fused_) return apply(compute_terms(b, actor_update_due()));
  const bool with_actor = actor_update_due();
  UpdateStats s = fused_->update(b, with_actor);
  ++updates_;
  if (with_actor && cfg_.tau > 0) soft_update_target(cfg_.tau);
  return s;
}

UpdateStats Learner::apply(const Terms& t) {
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
  ++updates_;
  if (with_actor && cfg_.tau > 0) soft_update_target(cfg_.tau);

  UpdateStats s;
  s.critic_loss = t.critic_loss.item<double>();
  s.mean_q = t.q_a.detach().mean().item<double>();
  s.actor_updated = with_actor;
  if (with_actor) {
    s.actor_loss = t.actor_loss.item<double>();
    s.active_fraction = (t.delta_a != 0).any(1).to(torch::kFloat32).mean().item<double>();
  }
  return s;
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
