#include "agent/fused_learner.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "nn/dense.hpp"
#include "nn/layer_shapes.hpp"

namespace cdacn::agent {

namespace dense = nn::dense;
using fused::data;
using fused::Layers;

std::string FusedLearner::unsupported_reason(const nn::NetConfig& net, const LearnerConfig& cfg) {
  if (cfg.precision != Precision::FP32) return "precision " + to_string(cfg.precision);
  if (net.twin_critics) return "twin critics (TD3)";
  if (cfg.target_noise > 0) return "target-policy smoothing noise";
  return "";
}

const nn::dense::Kernels& FusedLearner::kernels_for(const nn::NetConfig& net) {
  return !net.pixels && dense::avx512_available() ? dense::avx512() : dense::onednn();
}

FusedLearner::FusedLearner(const LearnerParts& p)
    : UpdateBackend(p.cfg.rule),
      online_(p.online),
      target_(p.target),
      actor_opt_(p.actor_opt),
      critic_opt_(p.critic_opt),
      k_(kernels_for(p.net)),
      rule_(p.cfg.rule),
      guards_(p.cfg.guards),
      gamma_(static_cast<float>(p.cfg.gamma)),
      action_l2_(static_cast<float>(p.cfg.action_l2)),
      pixels_(p.net.pixels),
      consolidated_(p.net.consolidated),
      torso_in_both_(p.torso_in_both),
      // Which torso each loss trains: its own when separate; the shared one unless the
      // routing detaches that head's features.
      actor_reaches_torso_(!p.net.consolidated || p.net.routing != nn::TorsoRouting::CriticOnly),
      critic_reaches_torso_(!p.net.consolidated || p.net.routing != nn::TorsoRouting::ActorOnly),
      slope_(static_cast<float>(p.net.leaky_slope)),
      obs_dim_(p.net.obs_dim),
      features_(p.net.features),
      hidden_(p.net.head_hidden),
      actions_(p.net.action_dim),
      online_layers_(fused::layers_of(p.online)),
      target_layers_(fused::layers_of(p.target)),
      grad_actor_(fused::zero_gradients(online_layers_)),
      grad_critic_(fused::zero_gradients(online_layers_)) {
  const std::string why = unsupported_reason(p.net, p.cfg);
  if (!why.empty()) throw Error("the fused learner cannot run " + why);
  if (pixels_) frame_sizes_ = {p.net.frames, nn::kInputSide, nn::kInputSide};
  for (torch::optim::Adam* opt : {&actor_opt_, &critic_opt_})
    if (fused::adam_options(*opt).amsgrad()) throw Error("the fused learner has no AMSGrad");
  actor_entries_ = entries_of(actor_opt_);
  critic_entries_ = entries_of(critic_opt_);
  std::size_t largest = 0;
  for (const Dense* d : fused::all_layers(online_layers_))
    largest = std::max(largest, static_cast<std::size_t>(d->in * d->out));
  for (const fused::Conv* c : fused::all_convs(online_layers_))
    largest = std::max(largest, static_cast<std::size_t>(c->weight.numel()));
  grad_sum_.assign(largest, 0.0f);
}

std::vector<FusedLearner::AdamEntry> FusedLearner::entries_of(torch::optim::Adam& opt) {
  // The entry of parameter p if it is the weight or bias of one of `layers` (linear or conv),
  // whose gradients are in the given buffers of grad_actor_ and grad_critic_.
  const auto find_in = [&](const torch::Tensor& p, const auto& layers, auto weights, auto biases,
                           std::vector<AdamEntry>& out) {
    for (std::size_t i = 0; i < layers.size(); ++i)
      for (const bool weight : {true, false}) {
        const torch::Tensor& mine = weight ? layers[i]->weight : layers[i]->bias;
        if (mine.unsafeGetTensorImpl() != p.unsafeGetTensorImpl()) continue;
        const auto buffers = weight ? weights : biases;
        out.push_back({p, (grad_actor_.*buffers)[i].data(), (grad_critic_.*buffers)[i].data()});
        return true;
      }
    return false;
  };
  const auto layers = fused::all_layers(online_layers_);
  const auto convs = fused::all_convs(online_layers_);
  std::vector<AdamEntry> entries;
  for (const auto& p : opt.param_groups().at(0).params())
    if (!find_in(p, layers, &Gradients::weight, &Gradients::bias, entries) &&
        !find_in(p, convs, &Gradients::conv_weight, &Gradients::conv_bias, entries))
      throw Error("fused learner: an optimiser holds a parameter of no layer");
  return entries;
}

void FusedLearner::size_buffers(std::int64_t rows) {
  if (rows == rows_) return;
  rows_ = rows;
  inv_rows_ = 0.5f / static_cast<float>(rows);
  const Layers& l = online_layers_;
  const std::int64_t critic_in = features_ + actions_;
  for (Pass* p : {&torso_, &target_torso_})
    fused::size_pass(*p, rows, fused::outs_of(l.torso), 0, l.conv, slope_);
  for (Pass* p : {&critic_torso_, &target_critic_torso_})
    fused::size_pass(*p, rows, fused::outs_of(l.critic_torso), 0, l.critic_conv, slope_);
  for (Pass* p : {&actor_head_, &target_actor_}) fused::size_pass(*p, rows, {hidden_, actions_});
  for (Pass* p : {&critic_head_, &critic_at_pi_, &target_critic_})
    fused::size_pass(*p, rows, {hidden_, 1}, critic_in);
  const auto n = static_cast<std::size_t>(rows);
  const auto na = static_cast<std::size_t>(rows * actions_);
  y_.assign(n, 0.0f);
  delta_c_.assign(n, 0.0f);
  dq_da_.assign(na, 0.0f);
  obs_.assign(static_cast<std::size_t>(pixels_ ? 0 : rows * obs_dim_), 0.0f);
  next_obs_.assign(obs_.size(), 0.0f);
  action_.assign(na, 0.0f);
  reward_.assign(n, 0.0f);
  terminated_.assign(n, 0.0f);
  std::int64_t widest = critic_in;
  for (const Dense* d : fused::all_layers(l)) widest = std::max({widest, d->in, d->out});
  d_out_.assign(static_cast<std::size_t>(rows * widest), 0.0f);
  d_hidden_.assign(static_cast<std::size_t>(rows * widest), 0.0f);
  d_input_.assign(static_cast<std::size_t>(rows * widest), 0.0f);
  d_critic_features_.assign(static_cast<std::size_t>(rows * features_), 0.0f);
  d_actor_features_.assign(static_cast<std::size_t>(rows * features_), 0.0f);
}

void FusedLearner::load_batch(const TrainBatch& b) {
  const auto as_float = [](const torch::Tensor& t) { return t.to(torch::kFloat32).contiguous(); };
  const torch::Tensor action = as_float(b.action), reward = as_float(b.reward),
                      terminated = as_float(b.terminated);
  const std::int64_t rows = b.obs.dim() > 0 ? b.obs.size(0) : 0;
  const bool obs_ok = pixels_ ? b.obs.dim() == 4 && b.obs.scalar_type() == torch::kUInt8 &&
                                    b.obs.sizes().slice(1) == torch::IntArrayRef(frame_sizes_)
                              : b.obs.dim() == 2 && b.obs.size(1) == obs_dim_;
  if (!obs_ok || rows < 1 || action.dim() != 2 || action.size(0) != rows ||
      action.size(1) != actions_ || reward.numel() != rows || terminated.numel() != rows ||
      b.next_obs.sizes() != b.obs.sizes() || b.next_obs.scalar_type() != b.obs.scalar_type())
    throw Error(pixels_ ? "fused learner: a minibatch of the wrong shape (pixels: uint8 frames "
                          "[B, " +
                              std::to_string(frame_sizes_[0]) + ", 84, 84])"
                        : "fused learner: a minibatch of the wrong shape");
  size_buffers(rows);
  if (pixels_) {
    frames_ = b.obs.contiguous();
    next_frames_ = b.next_obs.contiguous();
  } else {
    const torch::Tensor obs = as_float(b.obs), next_obs = as_float(b.next_obs);
    std::copy_n(data(obs), obs.numel(), obs_.data());
    std::copy_n(data(next_obs), next_obs.numel(), next_obs_.data());
  }
  std::copy_n(data(action), action.numel(), action_.data());
  std::copy_n(data(reward), rows, reward_.data());
  std::copy_n(data(terminated), rows, terminated_.data());
}

UpdateStats FusedLearner::update(const TrainBatch& b, bool with_actor) {
  load_batch(b);
  critic_target();                       // step 4, eq. (1)
  UpdateStats stats = critic_forward();  // step 5
  stats.actor_updated = with_actor;
  critic_backward();  // d L_C, as far as the torso
  if (with_actor) {
    const torch::Tensor delta_a = actor_direction(stats);  // eq. (2)-(5)
    actor_loss_gradient(data(delta_a), stats);             // step 6's loss
    actor_backward();                                      // d L_A, as far as the torso
  }
  torso_gradients(with_actor);
  adam_steps(with_actor);  // steps 6 and 7
  return stats;
}

// Step 4, eq. (1): y = r + gamma (1 - terminated) Q-(s', pi-(s')) from the target networks,
// into y_. LibTorchLearner::critic_target.
void FusedLearner::critic_target() {
  const Layers& l = target_layers_;
  const float* f = torso_forward(l, false, next_obs_, next_frames_, target_torso_);
  const float* fc =
      consolidated_ ? f : torso_forward(l, true, next_obs_, next_frames_, target_critic_torso_);
  const float* next_a = fused::actor_forward(k_, l, f, rows_, slope_, target_actor_);
  const float* next_q =
      fused::critic_forward(k_, l, fc, next_a, rows_, features_, actions_, slope_, target_critic_);
  // In LibTorch's order: reward + (gamma * (1 - terminated)) * next_q.
  for (std::int64_t i = 0; i < rows_; ++i)
    y_[i] = reward_[i] + (gamma_ * (1.0f - terminated_[i])) * next_q[i];
}

// Step 5: the online torso (once when consolidated; LibTorchLearner::compute_terms), then
// Q(s, a), deltaC = y - Q(s, a), and the statistics of L_C = mean 1/2 deltaC^2 and of Q
// (LibTorchLearner::critic_terms, and LibTorchLearner::step's statistics).
UpdateStats FusedLearner::critic_forward() {
  const Layers& l = online_layers_;
  f_actor_ = torso_forward(l, false, obs_, frames_, torso_);
  f_critic_ = consolidated_ ? f_actor_ : torso_forward(l, true, obs_, frames_, critic_torso_);
  const float* q_a = fused::critic_forward(k_, l, f_critic_, action_.data(), rows_, features_,
                                           actions_, slope_, critic_head_);
  UpdateStats stats;
  double sum_sq = 0, sum_q = 0;
  for (std::int64_t i = 0; i < rows_; ++i) {
    delta_c_[i] = y_[i] - q_a[i];
    sum_sq += static_cast<double>(delta_c_[i]) * delta_c_[i];
    sum_q += q_a[i];
  }
  stats.critic_loss = 0.5 * sum_sq / static_cast<double>(rows_);
  stats.mean_q = sum_q / static_cast<double>(rows_);
  return stats;
}

// d L_C back through the critic head (what autograd does in LibTorchLearner::step): d/dq of
// 0.5 mean(delta_c^2) is -2 delta_c * 0.5/B. Into grad_critic_ for the head's layers, and the
// features' part of the head's input gradient into d_critic_features_ where L_C reaches the
// torso.
void FusedLearner::critic_backward() {
  const Layers& l = online_layers_;
  const std::size_t c1 = fused::actor1_index(l) + 2, c2 = c1 + 1;
  const std::int64_t in = features_ + actions_;
  for (std::int64_t i = 0; i < rows_; ++i) d_out_[i] = -((2.0f * delta_c_[i]) * inv_rows_);
  k_.backward_weight(d_out_.data(), critic_head_.h[0].data(), rows_, 1, hidden_,
                     grad_critic_.weight[c2].data(), grad_critic_.bias[c2].data());
  k_.backward_input(d_out_.data(), rows_, 1, data(l.critic2.weight), hidden_, d_hidden_.data());
  k_.leaky_relu_backward(critic_head_.z[0].data(), critic_head_.z[0].size(), slope_,
                         d_hidden_.data());
  k_.backward_weight(d_hidden_.data(), critic_head_.input.data(), rows_, hidden_, in,
                     grad_critic_.weight[c1].data(), grad_critic_.bias[c1].data());
  if (!critic_reaches_torso_) return;
  k_.backward_input(d_hidden_.data(), rows_, hidden_, data(l.critic1.weight), in, d_input_.data());
  for (std::int64_t i = 0; i < rows_; ++i)
    std::copy_n(d_input_.data() + i * in, features_, d_critic_features_.data() + i * features_);
}

// pi(s), the rule's inputs and its direction deltaA (LibTorchLearner::actor_terms): Q(s, pi)
// with the critic's features where the rule reads it (S, H compare it with Q(s, a); G and H
// need the pass for dQ/da), dQ/da at pi where it needs that, then the same
// agent::actor_direction (eq. 2-5) as LibTorch's path; the share of samples better than pi
// into `stats`.
torch::Tensor FusedLearner::actor_direction(UpdateStats& stats) {
  const Layers& l = online_layers_;
  const std::int64_t rows = rows_;
  const float* pi = fused::actor_forward(k_, l, f_actor_, rows, slope_, actor_head_);
  const auto wrap = [rows](const float* p, std::int64_t cols) {
    return torch::from_blob(const_cast<float*>(p), {rows, cols}, torch::kFloat32);
  };
  RuleInputs in;
  in.a = wrap(action_.data(), actions_);
  in.pi = wrap(pi, actions_);
  in.q_a = wrap(critic_head_.h[1].data(), 1);
  in.delta_c = wrap(delta_c_.data(), 1);
  if (evaluates_q_at_pi())
    in.q_pi = wrap(fused::critic_forward(k_, l, f_critic_, pi, rows, features_, actions_, slope_,
                                         critic_at_pi_),
                   1);
  if (takes_action_gradient()) {
    action_gradient();
    in.dq_da = wrap(dq_da_.data(), actions_);
  }
  stats.better_sample_fraction = agent::better_sample_share(in.q_a, in.q_pi);
  return agent::actor_direction(rule_, in, guards_).contiguous();
}

// dQ/da at a = pi(s), into dq_da_: d(fc2 . leaky . fc1)/da, fc2's weight row in every sample,
// leaky', then fc1's action columns (LibTorch's backward of q_pi.sum(), the sum's gradient
// being 1). Reads the pass of Q(s, pi) (critic_at_pi_).
void FusedLearner::action_gradient() {
  const Layers& l = online_layers_;
  const float* w2 = data(l.critic2.weight);
  for (std::int64_t i = 0; i < rows_; ++i) std::copy_n(w2, hidden_, d_hidden_.data() + i * hidden_);
  k_.leaky_relu_backward(critic_at_pi_.z[0].data(), critic_at_pi_.z[0].size(), slope_,
                         d_hidden_.data());
  k_.backward_input_columns(d_hidden_.data(), rows_, hidden_, data(l.critic1.weight),
                            features_ + actions_, features_, actions_, dq_da_.data());
}

// Step 6's loss 1/2 ||pi - stopgrad(pi + deltaA)||^2 (agent::target_shift_loss): its value,
// and its gradient (pi - goal) * 2 * 0.5/B with the goal rounded to fp32 as LibTorch's path
// has it; with agent.action_l2 = c, plus action_penalty's c/2 ||pi||^2, whose gradient is
// c pi * 2 * 0.5/B. Through tanh into d_out_ (d L_A / d of the actor's last pre-activation).
void FusedLearner::actor_loss_gradient(const float* da, UpdateStats& stats) {
  const float* pi = actor_head_.h[1].data();
  double actor_sum = 0, pi_sum = 0;
  std::int64_t active = 0;
  for (std::int64_t i = 0; i < rows_; ++i) {
    bool any = false;
    for (std::int64_t n = 0; n < actions_; ++n) {
      const std::int64_t k = i * actions_ + n;
      const float goal = pi[k] + da[k];
      const float e = pi[k] - goal;
      actor_sum += static_cast<double>(e) * e;
      pi_sum += static_cast<double>(pi[k]) * pi[k];
      // Through tanh: d pi / d z = 1 - pi^2.
      d_out_[k] = ((2.0f * e + 2.0f * action_l2_ * pi[k]) * inv_rows_) * (1.0f - pi[k] * pi[k]);
      any = any || da[k] != 0;
    }
    active += any;
  }
  stats.actor_loss = 0.5 * (actor_sum + action_l2_ * pi_sum) / static_cast<double>(rows_);
  stats.active_fraction = static_cast<double>(active) / static_cast<double>(rows_);
}

// d L_A back through the actor head (what autograd does in LibTorchLearner::step), from d_out_:
// into grad_actor_ for the head's layers, and into d_actor_features_ where L_A reaches the
// torso.
void FusedLearner::actor_backward() {
  const Layers& l = online_layers_;
  const std::size_t a1 = fused::actor1_index(l), a2 = a1 + 1;
  k_.backward_weight(d_out_.data(), actor_head_.h[0].data(), rows_, actions_, hidden_,
                     grad_actor_.weight[a2].data(), grad_actor_.bias[a2].data());
  k_.backward_input(d_out_.data(), rows_, actions_, data(l.actor2.weight), hidden_,
                    d_hidden_.data());
  k_.leaky_relu_backward(actor_head_.z[0].data(), actor_head_.z[0].size(), slope_,
                         d_hidden_.data());
  k_.backward_weight(d_hidden_.data(), f_actor_, rows_, hidden_, features_,
                     grad_actor_.weight[a1].data(), grad_actor_.bias[a1].data());
  if (actor_reaches_torso_)
    k_.backward_input(d_hidden_.data(), rows_, hidden_, data(l.actor1.weight), features_,
                      d_actor_features_.data());
}

const float* FusedLearner::torso_forward(const Layers& l, bool critic, const Buffer& obs,
                                         const torch::Tensor& frames, Pass& pass) {
  const auto& layers = critic ? l.critic_torso : l.torso;
  if (!pixels_) return fused::torso_forward(k_, layers, obs.data(), rows_, slope_, pass);
  return fused::pixel_torso_forward(k_, critic ? l.critic_conv : l.conv, layers,
                                    frames.data_ptr<std::uint8_t>(), rows_, slope_, pass);
}

void FusedLearner::torso_backward(bool critic, const Pass& pass, const float* d_features,
                                  Gradients& grads) {
  const Layers& l = online_layers_;
  const auto& layers = critic ? l.critic_torso : l.torso;
  const std::size_t first_index = critic ? l.torso.size() : 0;
  // d_out_ holds d L / d h of the current layer, turned into d L / d z in place.
  std::copy_n(d_features, rows_ * features_, d_out_.data());
  for (std::size_t k = layers.size(); k-- > 0;) {
    const Dense& d = layers[k];
    k_.leaky_relu_backward(pass.z[k].data(), rows_ * d.out, slope_, d_out_.data());
    const float* x = k > 0 ? pass.h[k - 1].data() : pixels_ ? pass.conv->output() : obs_.data();
    k_.backward_weight(d_out_.data(), x, rows_, d.out, d.in, grads.weight[first_index + k].data(),
                       grads.bias[first_index + k].data());
    if (k == 0 && !pixels_) break;
    k_.backward_input(d_out_.data(), rows_, d.out, data(d.weight), d.in, d_hidden_.data());
    if (k > 0) std::copy_n(d_hidden_.data(), rows_ * d.in, d_out_.data());
  }
  if (!pixels_) return;
  // Through the conv layers, from d L / d (their flattened output) in d_hidden_.
  const std::size_t first_conv = critic ? l.conv.size() : 0;
  std::vector<float*> d_weights, d_biases;
  for (std::size_t i = 0; i < (critic ? l.critic_conv : l.conv).size(); ++i) {
    d_weights.push_back(grads.conv_weight[first_conv + i].data());
    d_biases.push_back(grads.conv_bias[first_conv + i].data());
  }
  pass.conv->backward(d_hidden_.data(), d_weights, d_biases);
}

// The torsos' gradients, both taken at the same parameters (LibTorchLearner::step: the two
// gradients of step_separately, or one backward of the losses' sum). Separate torsos: each
// loss its own. A shared torso in both optimisers (two-Adam): backpropagated once per loss,
// into each loss's buffer. Otherwise (summed, or a routing that detaches one head, or a
// critic-only step): what reaches the shared torso, summed at the features, backpropagated once.
void FusedLearner::torso_gradients(bool with_actor) {
  const bool split = with_actor && torso_in_both_;  // two Adam steps of the shared torso
  if (!consolidated_) {
    torso_backward(true, critic_torso_, d_critic_features_.data(), grad_critic_);
    if (with_actor) torso_backward(false, torso_, d_actor_features_.data(), grad_actor_);
  } else if (split) {
    torso_backward(false, torso_, d_critic_features_.data(), grad_critic_);
    torso_backward(false, torso_, d_actor_features_.data(), grad_actor_);
  } else {
    // LibTorch sums the two heads' gradients at the features, then backpropagates once.
    const bool from_critic = critic_reaches_torso_;
    const bool from_actor = with_actor && actor_reaches_torso_;
    if (!from_critic && !from_actor) return;
    const std::size_t n = static_cast<std::size_t>(rows_ * features_);
    for (std::size_t k = 0; k < n; ++k)
      d_critic_features_[k] =
          (from_critic ? d_critic_features_[k] : 0.0f) + (from_actor ? d_actor_features_[k] : 0.0f);
    // Into the critic's buffer: outside the split, an optimiser steps on the sum of both.
    torso_backward(false, torso_, d_critic_features_.data(), grad_critic_);
  }
}

// Step 6: the actor's Adam on kappa; step 7: the critic's Adam on theta (LibTorchLearner::step's
// actor_opt_.step() and critic_opt_.step()). With the shared torso in both, each Adam takes its
// own loss's gradient; otherwise each parameter has one loss's gradient in one of its two
// buffers, and each Adam takes their sum.
void FusedLearner::adam_steps(bool with_actor) {
  if (with_actor && torso_in_both_) {
    adam_step(actor_opt_, actor_entries_, true, false);
    adam_step(critic_opt_, critic_entries_, false, true);
  } else {
    if (with_actor) adam_step(actor_opt_, actor_entries_, true, true);
    adam_step(critic_opt_, critic_entries_, with_actor, true);
  }
}

void FusedLearner::adam_step(torch::optim::Adam& opt, const std::vector<AdamEntry>& entries,
                             bool use_actor, bool use_critic) {
  torch::NoGradGuard no_grad;
  const auto& o = fused::adam_options(opt);
  const double beta1 = std::get<0>(o.betas()), beta2 = std::get<1>(o.betas());
  for (const AdamEntry& e : entries) {
    auto& s = fused::adam_state(opt, e.param);
    s.step(s.step() + 1);
    const double t = static_cast<double>(s.step());
    dense::AdamStep step;
    step.beta1 = static_cast<float>(beta1);
    step.beta2 = static_cast<float>(beta2);
    step.one_minus_beta1 = static_cast<float>(1 - beta1);
    step.one_minus_beta2 = static_cast<float>(1 - beta2);
    step.eps = static_cast<float>(o.eps());
    step.weight_decay = static_cast<float>(o.weight_decay());
    step.step_size = static_cast<float>(o.lr() / (1 - std::pow(beta1, t)));
    step.sqrt_bias_correction2 = static_cast<float>(std::sqrt(1 - std::pow(beta2, t)));
    const std::int64_t n = e.param.numel();
    const float* g = use_actor ? e.grad_actor : e.grad_critic;
    if (use_actor && use_critic) {
      // At most one of the two is non-zero for a parameter here, so the sum is exact.
      for (std::int64_t i = 0; i < n; ++i) grad_sum_[i] = e.grad_actor[i] + e.grad_critic[i];
      g = grad_sum_.data();
    }
    k_.adam(data(e.param), g, data(s.exp_avg()), data(s.exp_avg_sq()), n, step);
  }
}

}  // namespace cdacn::agent
