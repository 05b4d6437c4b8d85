#pragma once
// The thesis's four actor update directions (section VII.A-D; docs/design.md), as pure
// functions of per-sample tensors. Shapes: q_a, q_pi, delta_c are [B, 1]; a, pi, dq_da are
// [B, N]; every result is deltaA, [B, N]. None of them needs gradients: the learner passes
// detached values and uses the result as a constant target shift (Algorithm 2 step 6).
#include <string>
#include <string_view>

#include <torch/torch.h>

#include "agent/actor_rule.hpp"

namespace cdacn::agent {

// Eq. (2), the sample rule (S): 1[q_a > q_pi] * (q_a - q_pi) / (a - pi), elementwise over
// action dimensions. Guard: the secant's run d_i = a_i - pi_i is taken as sign(d_i) *
// max(|d_i|, min_step), so the slope is at most (q_a - q_pi) / min_step; a dimension with
// d_i == 0 exactly gets 0 (no direction to move in).
torch::Tensor delta_sample(const torch::Tensor& q_a, const torch::Tensor& q_pi,
                           const torch::Tensor& a, const torch::Tensor& pi, double min_step);

// Eq. (3), TD: 1[delta_c > 0] * delta_c * (a - pi) / ||a - pi||_2.
// Guard: samples with ||a - pi|| <= min_norm give 0 (the replayed action is the policy's own:
// there is no direction).
torch::Tensor delta_td(const torch::Tensor& delta_c, const torch::Tensor& a,
                       const torch::Tensor& pi, double min_norm);

// Eq. (4), G: dQ(s, a)/da at a = pi(s) (ADHDP / deterministic policy gradient); the learner
// computes the gradient, this rule passes it through.
torch::Tensor delta_gradient(const torch::Tensor& dq_da);

// Eq. (5), H: the S direction for samples with q_a > q_pi, the G direction for the others.
torch::Tensor delta_hybrid(const torch::Tensor& q_a, const torch::Tensor& q_pi,
                           const torch::Tensor& dq_da, const torch::Tensor& a,
                           const torch::Tensor& pi, double min_step);

// The share of samples whose replayed action the critic rates above the policy's own,
// mean 1[q_a > q_pi] over [B, 1]: the samples eq. (2) (S) can move, and the samples eq. (5)
// (H) gives S's direction rather than G's. For G it is what the critic says of the replayed
// actions while the gradient ignores them. NaN when q_pi is undefined (TD does not evaluate
// Q(s, pi)); Error when the two shapes differ.
double better_sample_share(const torch::Tensor& q_a, const torch::Tensor& q_pi);

struct RuleInputs {
  torch::Tensor q_a, q_pi, dq_da, delta_c, a, pi;  // dq_da may be undefined for S and TD
};
struct RuleGuards {
  double secant_min_step = 1e-2;
  double td_min_norm = 1e-6;
};
// The rule's deltaA, [B, N]: the function above for `rule`. For the learners' inputs (float32
// CPU, contiguous, detached; TD with one action dimension) the same values by loops, bit for
// bit, without the tensor ops' per-op cost.
torch::Tensor actor_direction(ActorRule rule, const RuleInputs& in, const RuleGuards& guards);
// Whether actor_direction takes the loops for these inputs (G never needs to: dq_da itself).
bool direction_runs_as_loops(ActorRule rule, const RuleInputs& in);

// What a rule reads besides Q(s, a), deltaC, a and pi. Both update backends fill RuleInputs by
// these two functions alone, and the bench's FLOP count counts the critic's passes by them
// (tests/agent/update_backend_test.cpp holds them to each other).
// Whether the rule evaluates the critic at a = pi(s) (q_pi): S and H compare Q(s, pi) with
// Q(s, a), and G and H differentiate Q there; TD reads deltaC only.
bool needs_q_at_pi(ActorRule rule);
// Whether the rule needs dQ/da at a = pi(s) (dq_da; G and H). Implies needs_q_at_pi.
bool needs_action_gradient(ActorRule rule);

}  // namespace cdacn::agent
