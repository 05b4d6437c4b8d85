#include "agent/fused_learner.hpp"

#include <algorithm>
#include <cmath>

#include "agent/learner.hpp"
#include "core/error.hpp"
#include "nn/dense.hpp"

namespace cdacn::agent {

namespace dense = nn::dense;
using Dense = FusedLearner::Dense;
using Layers = FusedLearner::Layers;
using Pass = FusedLearner::Pass;
using Gradients = FusedLearner::Gradients;

namespace {

float* data(const torch::Tensor& t) { return t.data_ptr<float>(); }

// Every layer of a network, in the order Gradients are indexed: torso, critic torso, actor
// head, critic head.
std::vector<const Dense*> all_layers(const Layers& l) {
  std::vector<const Dense*> out;
  for (const auto& d : l.torso) out.push_back(&d);
  for (const auto& d : l.critic_torso) out.push_back(&d);
  for (const Dense* d : {&l.actor1, &l.actor2, &l.critic1, &l.critic2}) out.push_back(d);
  return out;
}
std::size_t actor1_index(const Layers& l) { return l.torso.size() + l.critic_torso.size(); }

// The linear layers of an ActorCritic by parameter name (nn/networks.cpp registers them as
// torso.layers.<i>, critic_torso.layers.<i>, actor.fc1/fc2, critic.fc1/fc2).
Layers layers_of(nn::ActorCriticImpl& net) {
  Layers l;
  const auto params = net.named_parameters(/*recurse=*/true);
  const auto dense = [&](const std::string& prefix) {
    const auto* w = params.find(prefix + ".weight");
    const auto* b = params.find(prefix + ".bias");
    if (!w || !b || w->dim() != 2) throw Error("fused learner: no linear layer '" + prefix + "'");
    if (w->scalar_type() != torch::kFloat32 || !w->is_contiguous() || !b->is_contiguous())
      throw Error("fused learner: layer '" + prefix + "' is not contiguous fp32");
    return Dense{*w, *b, w->size(1), w->size(0)};
  };
  for (const auto& item : params) {
    const std::string& key = item.key();
    for (const std::string torso : {"torso", "critic_torso"}) {
      const std::string head = torso + ".layers.";
      if (key.rfind(head, 0) == 0 && key.size() > 7 && key.substr(key.size() - 7) == ".weight") {
        auto& list = torso == "torso" ? l.torso : l.critic_torso;
        list.push_back(dense(key.substr(0, key.size() - 7)));
      }
    }
  }
  l.actor1 = dense("actor.fc1");
  l.actor2 = dense("actor.fc2");
  l.critic1 = dense("critic.fc1");
  l.critic2 = dense("critic.fc2");
  return l;
}

Gradients zero_gradients(const Layers& l) {
  Gradients g;
  for (const Dense* d : all_layers(l)) {
    g.weight.emplace_back(static_cast<std::size_t>(d->in * d->out), 0.0f);
    g.bias.emplace_back(static_cast<std::size_t>(d->out), 0.0f);
  }
  return g;
}

void leaky(const float* z, std::size_t n, float slope, float* h) {
  dense::leaky_relu(z, static_cast<std::int64_t>(n), slope, h);
}
void leaky_backward(const float* z, std::size_t n, float slope, float* d) {
  dense::leaky_relu_backward(z, static_cast<std::int64_t>(n), slope, d);
}

void size_pass(Pass& p, std::int64_t rows, const std::vector<std::int64_t>& outs,
               std::int64_t input = 0) {
  p.input.assign(static_cast<std::size_t>(rows * input), 0.0f);
  p.z.resize(outs.size());
  p.h.resize(outs.size());
  for (std::size_t l = 0; l < outs.size(); ++l) {
    p.z[l].assign(static_cast<std::size_t>(rows * outs[l]), 0.0f);
    p.h[l].assign(static_cast<std::size_t>(rows * outs[l]), 0.0f);
  }
}

std::vector<std::int64_t> outs_of(const std::vector<Dense>& layers) {
  std::vector<std::int64_t> outs;
  for (const auto& d : layers) outs.push_back(d.out);
  return outs;
}

// The torso: linear + leaky ReLU per layer. Returns the features (the last output).
const float* torso_forward(const std::vector<Dense>& layers, const float* obs, std::int64_t rows,
                           float slope, Pass& p) {
  const float* x = obs;
  for (std::size_t l = 0; l < layers.size(); ++l) {
    const Dense& d = layers[l];
    dense::forward(x, rows, d.in, data(d.weight), data(d.bias), d.out, p.z[l].data());
    leaky(p.z[l].data(), p.z[l].size(), slope, p.h[l].data());
    x = p.h[l].data();
  }
  return x;
}

// Actor head: tanh(fc2(leaky(fc1(f)))), pi in p.h[1].
const float* actor_forward(const Layers& l, const float* f, std::int64_t rows, float slope,
                           Pass& p) {
  dense::forward(f, rows, l.actor1.in, data(l.actor1.weight), data(l.actor1.bias), l.actor1.out,
                 p.z[0].data());
  leaky(p.z[0].data(), p.z[0].size(), slope, p.h[0].data());
  dense::forward(p.h[0].data(), rows, l.actor2.in, data(l.actor2.weight), data(l.actor2.bias),
                 l.actor2.out, p.z[1].data());
  std::transform(p.z[1].begin(), p.z[1].end(), p.h[1].begin(), [](float z) { return std::tanh(z); });
  return p.h[1].data();
}

// Critic head: fc2(leaky(fc1([f, a]))), Q in p.h[1] (= p.z[1]).
const float* critic_forward(const Layers& l, const float* f, const float* a, std::int64_t rows,
                            std::int64_t features, std::int64_t actions, float slope, Pass& p) {
  const std::int64_t in = features + actions;
  for (std::int64_t i = 0; i < rows; ++i) {
    std::copy_n(f + i * features, features, p.input.data() + i * in);
    std::copy_n(a + i * actions, actions, p.input.data() + i * in + features);
  }
  dense::forward(p.input.data(), rows, in, data(l.critic1.weight), data(l.critic1.bias),
                 l.critic1.out, p.z[0].data());
  leaky(p.z[0].data(), p.z[0].size(), slope, p.h[0].data());
  dense::forward(p.h[0].data(), rows, l.critic2.in, data(l.critic2.weight), data(l.critic2.bias),
                 1, p.z[1].data());
  p.h[1] = p.z[1];
  return p.h[1].data();
}

// Adam's hyper-parameters of an optimiser's one group (the learner makes one per optimiser).
const torch::optim::AdamOptions& adam_options(torch::optim::Adam& opt) {
  return static_cast<const torch::optim::AdamOptions&>(opt.param_groups().at(0).options());
}

// The optimiser's state for `p`, created as torch::optim::Adam::step creates it.
torch::optim::AdamParamState& adam_state(torch::optim::Adam& opt, const torch::Tensor& p) {
  const std::string key = c10::guts::to_string(p.unsafeGetTensorImpl());
  auto& states = opt.state();
  auto it = states.find(key);
  if (it == states.end()) {
    auto s = std::make_unique<torch::optim::AdamParamState>();
    s->step(0);
    s->exp_avg(torch::zeros_like(p, torch::MemoryFormat::Preserve));
    s->exp_avg_sq(torch::zeros_like(p, torch::MemoryFormat::Preserve));
    it = states.emplace(key, std::move(s)).first;
  }
  auto& s = static_cast<torch::optim::AdamParamState&>(*it->second);
  // A state read from a checkpoint is used through raw pointers: it must be dense fp32 of the
  // parameter's size (made so if only the layout differs).
  for (const bool first : {true, false}) {
    const torch::Tensor& t = first ? s.exp_avg() : s.exp_avg_sq();
    if (!t.defined() || t.scalar_type() != torch::kFloat32 || t.sizes() != p.sizes())
      throw Error("fused learner: an Adam state does not match its parameter's shape");
    if (!t.is_contiguous()) {
      if (first) s.exp_avg(t.contiguous());
      else s.exp_avg_sq(t.contiguous());
    }
  }
  return s;
}

}  // namespace

std::string FusedLearner::unsupported_reason(const nn::NetConfig& net, const LearnerConfig& cfg) {
  if (net.pixels) return "pixel observations (it runs the state networks only)";
  if (cfg.precision != Precision::FP32) return "precision " + to_string(cfg.precision);
  if (net.twin_critics) return "twin critics (TD3)";
  if (cfg.target_noise > 0) return "target-policy smoothing noise";
  if (!dense::available()) return "this CPU has no AVX-512 (F, DQ, VL, BW)";
  return "";
}

FusedLearner::FusedLearner(nn::ActorCriticImpl& online, nn::ActorCriticImpl& target,
                           torch::optim::Adam& actor_opt, torch::optim::Adam& critic_opt,
                           const nn::NetConfig& net, const LearnerConfig& cfg, bool torso_in_both)
    : online_(online),
      target_(target),
      actor_opt_(actor_opt),
      critic_opt_(critic_opt),
      rule_(cfg.rule),
      guards_(cfg.guards),
      gamma_(static_cast<float>(cfg.gamma)),
      action_l2_(static_cast<float>(cfg.action_l2)),
      consolidated_(net.consolidated),
      torso_in_both_(torso_in_both),
      // Which torso each loss trains: its own when separate; the shared one unless the
      // routing detaches that head's features.
      actor_reaches_torso_(!net.consolidated || net.routing != nn::TorsoRouting::CriticOnly),
      critic_reaches_torso_(!net.consolidated || net.routing != nn::TorsoRouting::ActorOnly),
      slope_(static_cast<float>(net.leaky_slope)),
      obs_dim_(net.obs_dim),
      features_(net.features),
      hidden_(net.head_hidden),
      actions_(net.action_dim),
      online_layers_(layers_of(online)),
      target_layers_(layers_of(target)),
      grad_actor_(zero_gradients(online_layers_)),
      grad_critic_(zero_gradients(online_layers_)) {
  const std::string why = unsupported_reason(net, cfg);
  if (!why.empty()) throw Error("the fused learner cannot run " + why);
  for (torch::optim::Adam* opt : {&actor_opt, &critic_opt})
    if (adam_options(*opt).amsgrad()) throw Error("the fused learner has no AMSGrad");
  actor_entries_ = entries_of(actor_opt);
  critic_entries_ = entries_of(critic_opt);
  std::size_t largest = 0;
  for (const Dense* d : all_layers(online_layers_))
    largest = std::max(largest, static_cast<std::size_t>(d->in * d->out));
  grad_sum_.assign(largest, 0.0f);
}

std::vector<FusedLearner::AdamEntry> FusedLearner::entries_of(torch::optim::Adam& opt) {
  const auto layers = all_layers(online_layers_);
  std::vector<AdamEntry> entries;
  for (const auto& p : opt.param_groups().at(0).params()) {
    bool found = false;
    for (std::size_t i = 0; i < layers.size() && !found; ++i) {
      for (const bool weight : {true, false}) {
        const torch::Tensor& mine = weight ? layers[i]->weight : layers[i]->bias;
        if (mine.unsafeGetTensorImpl() != p.unsafeGetTensorImpl()) continue;
        const auto& ga = weight ? grad_actor_.weight[i] : grad_actor_.bias[i];
        const auto& gc = weight ? grad_critic_.weight[i] : grad_critic_.bias[i];
        entries.push_back({p, ga.data(), gc.data()});
        found = true;
        break;
      }
    }
    if (!found) throw Error("fused learner: an optimiser holds a parameter of no linear layer");
  }
  return entries;
}

void FusedLearner::size_buffers(std::int64_t rows) {
  if (rows == rows_) return;
  rows_ = rows;
  const auto& l = online_layers_;
  const std::int64_t critic_in = features_ + actions_;
  for (Pass* p : {&torso_, &target_torso_}) size_pass(*p, rows, outs_of(l.torso));
  for (Pass* p : {&critic_torso_, &target_critic_torso_}) size_pass(*p, rows, outs_of(l.critic_torso));
  for (Pass* p : {&actor_head_, &target_actor_}) size_pass(*p, rows, {hidden_, actions_});
  for (Pass* p : {&critic_head_, &critic_at_pi_, &target_critic_})
    size_pass(*p, rows, {hidden_, 1}, critic_in);
  const auto n = static_cast<std::size_t>(rows);
  const auto na = static_cast<std::size_t>(rows * actions_);
  y_.assign(n, 0.0f);
  delta_c_.assign(n, 0.0f);
  dq_da_.assign(na, 0.0f);
  obs_.assign(static_cast<std::size_t>(rows * obs_dim_), 0.0f);
  next_obs_.assign(obs_.size(), 0.0f);
  action_.assign(na, 0.0f);
  std::int64_t widest = critic_in;
  for (const Dense* d : all_layers(l)) widest = std::max({widest, d->in, d->out});
  d_out_.assign(static_cast<std::size_t>(rows * widest), 0.0f);
  d_hidden_.assign(static_cast<std::size_t>(rows * widest), 0.0f);
  d_input_.assign(static_cast<std::size_t>(rows * widest), 0.0f);
  d_critic_features_.assign(static_cast<std::size_t>(rows * features_), 0.0f);
  d_actor_features_.assign(static_cast<std::size_t>(rows * features_), 0.0f);
}

void FusedLearner::critic_target(const float* next_obs, const float* reward,
                                 const float* terminated) {
  const Layers& l = target_layers_;
  const float* f = torso_forward(l.torso, next_obs, rows_, slope_, target_torso_);
  const float* fc =
      consolidated_ ? f : torso_forward(l.critic_torso, next_obs, rows_, slope_, target_critic_torso_);
  const float* next_a = actor_forward(l, f, rows_, slope_, target_actor_);
  const float* next_q =
      critic_forward(l, fc, next_a, rows_, features_, actions_, slope_, target_critic_);
  // In LibTorch's order: reward + (gamma * (1 - terminated)) * next_q.
  for (std::int64_t i = 0; i < rows_; ++i)
    y_[i] = reward[i] + (gamma_ * (1.0f - terminated[i])) * next_q[i];
}

void FusedLearner::torso_backward(const std::vector<Dense>& layers, std::size_t first_index,
                                  const Pass& pass, const float* obs, const float* d_features,
                                  Gradients& grads) {
  // d_out_ holds d L / d h of the current layer, turned into d L / d z in place.
  std::copy_n(d_features, rows_ * features_, d_out_.data());
  for (std::size_t k = layers.size(); k-- > 0;) {
    const Dense& d = layers[k];
    leaky_backward(pass.z[k].data(), static_cast<std::size_t>(rows_ * d.out), slope_, d_out_.data());
    const float* x = k == 0 ? obs : pass.h[k - 1].data();
    dense::backward_weight(d_out_.data(), x, rows_, d.out, d.in,
                           grads.weight[first_index + k].data(), grads.bias[first_index + k].data());
    if (k == 0) break;
    dense::backward_input(d_out_.data(), rows_, d.out, data(d.weight), d.in, d_hidden_.data());
    std::copy_n(d_hidden_.data(), rows_ * d.in, d_out_.data());
  }
}

void FusedLearner::adam_step(torch::optim::Adam& opt, const std::vector<AdamEntry>& entries,
                             bool use_actor, bool use_critic) {
  torch::NoGradGuard no_grad;
  const auto& o = adam_options(opt);
  const double beta1 = std::get<0>(o.betas()), beta2 = std::get<1>(o.betas());
  for (const AdamEntry& e : entries) {
    auto& s = adam_state(opt, e.param);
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
    dense::adam(data(e.param), g, data(s.exp_avg()), data(s.exp_avg_sq()), n, step);
  }
}

UpdateStats FusedLearner::update(const TrainBatch& b, bool with_actor) {
  const auto as_float = [](const torch::Tensor& t) {
    return t.to(torch::kFloat32).contiguous();
  };
  const torch::Tensor obs = as_float(b.obs), action = as_float(b.action),
                      reward = as_float(b.reward), next_obs = as_float(b.next_obs),
                      terminated = as_float(b.terminated);
  const std::int64_t rows = obs.size(0);
  if (obs.dim() != 2 || obs.size(1) != obs_dim_ || action.size(0) != rows ||
      action.size(1) != actions_ || reward.numel() != rows || terminated.numel() != rows ||
      next_obs.sizes() != obs.sizes())
    throw Error("fused learner: a minibatch of the wrong shape");
  size_buffers(rows);
  std::copy_n(data(obs), obs.numel(), obs_.data());
  std::copy_n(data(next_obs), next_obs.numel(), next_obs_.data());
  std::copy_n(data(action), action.numel(), action_.data());
  const float* a = action_.data();
  const float* s = obs_.data();
  const Layers& l = online_layers_;
  const float inv_rows = 0.5f / static_cast<float>(rows);  // d(0.5 mean(x^2))/dx = 2x * this

  critic_target(next_obs_.data(), data(reward), data(terminated));  // step 4, eq. (1)

  // Step 5: the online networks, one torso pass when consolidated.
  const float* f_actor = torso_forward(l.torso, s, rows, slope_, torso_);
  const float* f_critic =
      consolidated_ ? f_actor : torso_forward(l.critic_torso, s, rows, slope_, critic_torso_);
  const float* q_a = critic_forward(l, f_critic, a, rows, features_, actions_, slope_, critic_head_);
  UpdateStats stats;
  double sum_sq = 0, sum_q = 0;
  for (std::int64_t i = 0; i < rows; ++i) {
    delta_c_[i] = y_[i] - q_a[i];
    sum_sq += static_cast<double>(delta_c_[i]) * delta_c_[i];
    sum_q += q_a[i];
  }
  stats.critic_loss = 0.5 * sum_sq / static_cast<double>(rows);
  stats.mean_q = sum_q / static_cast<double>(rows);
  stats.actor_updated = with_actor;

  // d L_C: d/dq of 0.5 mean(delta_c^2) is -2 delta_c * 0.5/B; back through the critic head.
  const std::size_t c1 = actor1_index(l) + 2, c2 = c1 + 1, a1 = actor1_index(l), a2 = a1 + 1;
  for (std::int64_t i = 0; i < rows; ++i) d_out_[i] = -((2.0f * delta_c_[i]) * inv_rows);
  dense::backward_weight(d_out_.data(), critic_head_.h[0].data(), rows, 1, hidden_,
                         grad_critic_.weight[c2].data(), grad_critic_.bias[c2].data());
  dense::backward_input(d_out_.data(), rows, 1, data(l.critic2.weight), hidden_, d_hidden_.data());
  leaky_backward(critic_head_.z[0].data(), critic_head_.z[0].size(), slope_, d_hidden_.data());
  dense::backward_weight(d_hidden_.data(), critic_head_.input.data(), rows, hidden_,
                         features_ + actions_, grad_critic_.weight[c1].data(),
                         grad_critic_.bias[c1].data());
  if (critic_reaches_torso_) {
    dense::backward_input(d_hidden_.data(), rows, hidden_, data(l.critic1.weight),
                          features_ + actions_, d_input_.data());
    for (std::int64_t i = 0; i < rows; ++i)
      std::copy_n(d_input_.data() + i * (features_ + actions_), features_,
                  d_critic_features_.data() + i * features_);
  }

  if (with_actor) {
    const float* pi = actor_forward(l, f_actor, rows, slope_, actor_head_);
    RuleInputs in;
    const auto wrap = [rows](const float* p, std::int64_t cols) {
      return torch::from_blob(const_cast<float*>(p), {rows, cols}, torch::kFloat32);
    };
    in.a = wrap(a, actions_);
    in.pi = wrap(pi, actions_);
    in.q_a = wrap(q_a, 1);
    in.delta_c = wrap(delta_c_.data(), 1);
    // Q(s, pi(s)) with the critic's features (S and H compare it with Q(s, a)), and dQ/da
    // there (G and H). TD needs neither.
    if (rule_ != ActorRule::TemporalDifference)
      in.q_pi = wrap(critic_forward(l, f_critic, pi, rows, features_, actions_, slope_,
                                    critic_at_pi_),
                     1);
    if (needs_action_gradient(rule_)) {
      // dQ/da = d(fc2 . leaky . fc1)/da: fc2's weight row in every sample, leaky', then fc1's
      // action columns (LibTorch's backward of q_pi.sum(), the sum's gradient being 1).
      const float* w2 = data(l.critic2.weight);
      for (std::int64_t i = 0; i < rows; ++i) std::copy_n(w2, hidden_, d_hidden_.data() + i * hidden_);
      leaky_backward(critic_at_pi_.z[0].data(), critic_at_pi_.z[0].size(), slope_, d_hidden_.data());
      dense::backward_input_columns(d_hidden_.data(), rows, hidden_, data(l.critic1.weight),
                                    features_ + actions_, features_, actions_, dq_da_.data());
      in.dq_da = wrap(dq_da_.data(), actions_);
    }
    // The rule's direction deltaA (agent/actor_rules.hpp), the same functions as LibTorch's path.
    const torch::Tensor delta_a = actor_direction(rule_, in, guards_).contiguous();
    const float* da = data(delta_a);
    // Step 6's loss 1/2 ||pi - stopgrad(pi + deltaA)||^2: its value, and its gradient
    // (pi - goal) * 2 * 0.5/B with the goal rounded to fp32 as LibTorch's path has it; with
    // agent.action_l2 = c, plus action_penalty's c/2 ||pi||^2, whose gradient is c pi * 2 * 0.5/B.
    double actor_sum = 0, pi_sum = 0;
    std::int64_t active = 0;
    for (std::int64_t i = 0; i < rows; ++i) {
      bool any = false;
      for (std::int64_t n = 0; n < actions_; ++n) {
        const std::int64_t k = i * actions_ + n;
        const float goal = pi[k] + da[k];
        const float e = pi[k] - goal;
        actor_sum += static_cast<double>(e) * e;
        pi_sum += static_cast<double>(pi[k]) * pi[k];
        // Through tanh: d pi / d z = 1 - pi^2.
        d_out_[k] = ((2.0f * e + 2.0f * action_l2_ * pi[k]) * inv_rows) * (1.0f - pi[k] * pi[k]);
        any = any || da[k] != 0;
      }
      active += any;
    }
    stats.actor_loss = 0.5 * (actor_sum + action_l2_ * pi_sum) / static_cast<double>(rows);
    stats.active_fraction = static_cast<double>(active) / static_cast<double>(rows);

    dense::backward_weight(d_out_.data(), actor_head_.h[0].data(), rows, actions_, hidden_,
                           grad_actor_.weight[a2].data(), grad_actor_.bias[a2].data());
    dense::backward_input(d_out_.data(), rows, actions_, data(l.actor2.weight), hidden_,
                          d_hidden_.data());
    leaky_backward(actor_head_.z[0].data(), actor_head_.z[0].size(), slope_, d_hidden_.data());
    dense::backward_weight(d_hidden_.data(), f_actor, rows, hidden_, features_,
                           grad_actor_.weight[a1].data(), grad_actor_.bias[a1].data());
    if (actor_reaches_torso_)
      dense::backward_input(d_hidden_.data(), rows, hidden_, data(l.actor1.weight), features_,
                            d_actor_features_.data());
  }

  // The torsos' gradients (steps 6 and 7 take them at the same parameters).
  const bool split = with_actor && torso_in_both_;  // two Adam steps of the shared torso
  const std::size_t critic_torso_index = l.torso.size();
  if (!consolidated_) {
    torso_backward(l.critic_torso, critic_torso_index, critic_torso_, s,
                   d_critic_features_.data(), grad_critic_);
    if (with_actor)
      torso_backward(l.torso, 0, torso_, s, d_actor_features_.data(), grad_actor_);
  } else if (split) {
    torso_backward(l.torso, 0, torso_, s, d_critic_features_.data(), grad_critic_);
    torso_backward(l.torso, 0, torso_, s, d_actor_features_.data(), grad_actor_);
  } else {
    // One backward of what reaches the shared torso (LibTorch sums the two heads' gradients
    // at the features, then backpropagates once).
    const bool from_critic = critic_reaches_torso_;
    const bool from_actor = with_actor && actor_reaches_torso_;
    if (from_critic || from_actor) {
      const std::size_t n = static_cast<std::size_t>(rows * features_);
      for (std::size_t k = 0; k < n; ++k)
        d_critic_features_[k] = (from_critic ? d_critic_features_[k] : 0.0f) +
                                (from_actor ? d_actor_features_[k] : 0.0f);
      // Into the critic's buffer: outside the split, an optimiser steps on the sum of both.
      torso_backward(l.torso, 0, torso_, s, d_critic_features_.data(), grad_critic_);
    }
  }

  // Step 6: the actor's Adam on kappa; step 7: the critic's Adam on theta.
  if (split) {
    adam_step(actor_opt_, actor_entries_, true, false);
    adam_step(critic_opt_, critic_entries_, false, true);
  } else {
    if (with_actor) adam_step(actor_opt_, actor_entries_, true, true);
    adam_step(critic_opt_, critic_entries_, with_actor, true);
  }
  return stats;
}

}  // namespace cdacn::agent
