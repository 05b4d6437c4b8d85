#include "agent/actor_rules.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.hpp"

namespace cdacn::agent {

torch::Tensor delta_sample(const torch::Tensor& q_a, const torch::Tensor& q_pi,
                           const torch::Tensor& a, const torch::Tensor& pi, double min_step) {
  const torch::Tensor d = a - pi;
  const torch::Tensor run = torch::sign(d) * torch::clamp_min(d.abs(), min_step);
  const torch::Tensor rise = (q_a - q_pi) * (q_a > q_pi);  // [B, 1], zero where not better
  // Where d == 0 the run is 0 too: 0 / 0 would be NaN, so those dimensions are set to 0.
  return torch::where(d == 0, torch::zeros_like(d), rise / run);
}

torch::Tensor delta_td(const torch::Tensor& delta_c, const torch::Tensor& a,
                       const torch::Tensor& pi, double min_norm) {
  const torch::Tensor d = a - pi;
  const torch::Tensor norm = d.norm(2, /*dim=*/1, /*keepdim=*/true);
  const torch::Tensor gain =
      torch::where((delta_c > 0) & (norm > min_norm), delta_c / torch::clamp_min(norm, min_norm),
                   torch::zeros_like(delta_c));
  return gain * d;
}

torch::Tensor delta_gradient(const torch::Tensor& dq_da) { return dq_da; }

torch::Tensor delta_hybrid(const torch::Tensor& q_a, const torch::Tensor& q_pi,
                           const torch::Tensor& dq_da, const torch::Tensor& a,
                           const torch::Tensor& pi, double min_step) {
  return torch::where(q_a > q_pi, delta_sample(q_a, q_pi, a, pi, min_step), dq_da);
}

double better_sample_share(const torch::Tensor& q_a, const torch::Tensor& q_pi) {
  if (!q_pi.defined()) return std::numeric_limits<double>::quiet_NaN();
  if (q_a.sizes() != q_pi.sizes())
    throw Error("better_sample_share: Q(s, a) and Q(s, pi) differ in shape");
  // The learners' case (float32 on the CPU) as one loop: four tensor ops on 32 values cost
  // ~7 us, ~1% of a fused state iteration on AVX2 (docs/benchmarks.md). k / n either way, bit
  // for bit.
  if (q_a.is_cpu() && q_pi.is_cpu() && q_a.scalar_type() == torch::kFloat32 &&
      q_pi.scalar_type() == torch::kFloat32 && q_a.is_contiguous() && q_pi.is_contiguous() &&
      q_a.numel() > 0) {
    const float* a = q_a.data_ptr<float>();
    const float* p = q_pi.data_ptr<float>();
    const std::int64_t n = q_a.numel();
    std::int64_t better = 0;
    for (std::int64_t i = 0; i < n; ++i) better += a[i] > p[i] ? 1 : 0;
    return static_cast<double>(better) / static_cast<double>(n);
  }
  return (q_a > q_pi).to(torch::kFloat64).mean().item<double>();
}

bool needs_q_at_pi(ActorRule rule) {
  switch (rule) {
    case ActorRule::Sample: return true;
    case ActorRule::TemporalDifference: return false;
    case ActorRule::Gradient: return true;
    case ActorRule::Hybrid: return true;
  }
  throw Error("unknown actor rule");
}

bool needs_action_gradient(ActorRule rule) {
  switch (rule) {
    case ActorRule::Sample: return false;
    case ActorRule::TemporalDifference: return false;
    case ActorRule::Gradient: return true;
    case ActorRule::Hybrid: return true;
  }
  throw Error("unknown actor rule");
}

namespace {
bool is_plain(const torch::Tensor& t, std::int64_t rows, std::int64_t cols) {
  return t.defined() && t.is_cpu() && t.scalar_type() == torch::kFloat32 && t.is_contiguous() &&
         !t.requires_grad() && t.dim() == 2 && t.size(0) == rows && t.size(1) == cols;
}

}  // namespace

// The learners' case as loops: float32 CPU tensors, contiguous, none needing gradients, q_a
// (and q_pi, delta_c, as the rule reads them) [B, 1], a, pi and dq_da [B, N]; for TD only N = 1,
// where ||a - pi|| is sqrt(d * d) as LibTorch's reduction computes it (for N > 1 its summation
// order is its own). The tensor ops above cost 20-47 us for S, TD and H on 32 values, ~3% of
// a fused state iteration on AVX2 (docs/benchmarks.md); the loops give the same values bit for
// bit, each step the tensor op's float operation (tests/agent/actor_rules_test.cpp).
bool direction_runs_as_loops(ActorRule rule, const RuleInputs& in) {
  if (!in.a.defined() || in.a.dim() != 2) return false;
  const std::int64_t rows = in.a.size(0), cols = in.a.size(1);
  if (rows == 0 || cols == 0 || !is_plain(in.a, rows, cols) || !is_plain(in.pi, rows, cols))
    return false;
  switch (rule) {
    case ActorRule::Sample: return is_plain(in.q_a, rows, 1) && is_plain(in.q_pi, rows, 1);
    case ActorRule::TemporalDifference: return cols == 1 && is_plain(in.delta_c, rows, 1);
    case ActorRule::Gradient: return false;  // dq_da itself: nothing to compute
    case ActorRule::Hybrid:
      return is_plain(in.q_a, rows, 1) && is_plain(in.q_pi, rows, 1) &&
             is_plain(in.dq_da, rows, cols);
  }
  return false;
}

namespace {
// torch::sign: 0 for 0, -0 and NaN.
float sign_of(float x) { return static_cast<float>((0.0f < x) - (x < 0.0f)); }
// torch::clamp_min with a float bound: NaN stays NaN (std::max returns its first argument).
float clamp_min_of(float x, float bound) { return std::max(x, bound); }

// Eq. (2) for one element, as delta_sample's ops: where(d == 0, 0, rise / run).
float sample_element(float q_a, float q_pi, float a, float pi, float min_step) {
  const float d = a - pi;
  const float run = sign_of(d) * clamp_min_of(std::abs(d), min_step);
  const float rise = (q_a - q_pi) * (q_a > q_pi ? 1.0f : 0.0f);
  return d == 0.0f ? 0.0f : rise / run;
}

torch::Tensor direction_by_loops(ActorRule rule, const RuleInputs& in, const RuleGuards& g) {
  const std::int64_t rows = in.a.size(0), cols = in.a.size(1);
  torch::Tensor out = torch::empty({rows, cols}, torch::kFloat32);
  float* o = out.data_ptr<float>();
  const float* a = in.a.data_ptr<float>();
  const float* pi = in.pi.data_ptr<float>();
  if (rule == ActorRule::TemporalDifference) {  // eq. (3), one action dimension
    const float* dc = in.delta_c.data_ptr<float>();
    const auto min_norm = static_cast<float>(g.td_min_norm);
    for (std::int64_t i = 0; i < rows; ++i) {
      const float d = a[i] - pi[i];
      const float norm = std::sqrt(d * d);
      const float gain =
          dc[i] > 0.0f && norm > min_norm ? dc[i] / clamp_min_of(norm, min_norm) : 0.0f;
      o[i] = gain * d;
    }
    return out;
  }
  // Eq. (2) (S), or eq. (5) (H): S's element where q_a > q_pi, dq_da's otherwise.
  const float* q_a = in.q_a.data_ptr<float>();
  const float* q_pi = in.q_pi.data_ptr<float>();
  const float* dq_da = rule == ActorRule::Hybrid ? in.dq_da.data_ptr<float>() : nullptr;
  const auto min_step = static_cast<float>(g.secant_min_step);
  for (std::int64_t i = 0; i < rows; ++i)
    for (std::int64_t j = 0; j < cols; ++j) {
      const std::int64_t k = i * cols + j;
      o[k] = dq_da && !(q_a[i] > q_pi[i]) ? dq_da[k]
                                          : sample_element(q_a[i], q_pi[i], a[k], pi[k], min_step);
    }
  return out;
}
}  // namespace

torch::Tensor actor_direction(ActorRule rule, const RuleInputs& in, const RuleGuards& g) {
  if (direction_runs_as_loops(rule, in)) return direction_by_loops(rule, in, g);
  switch (rule) {
    case ActorRule::Sample: return delta_sample(in.q_a, in.q_pi, in.a, in.pi, g.secant_min_step);
    case ActorRule::TemporalDifference: return delta_td(in.delta_c, in.a, in.pi, g.td_min_norm);
    case ActorRule::Gradient: return delta_gradient(in.dq_da);
    case ActorRule::Hybrid:
      return delta_hybrid(in.q_a, in.q_pi, in.dq_da, in.a, in.pi, g.secant_min_step);
  }
  throw Error("unknown actor rule");
}

}  // namespace cdacn::agent
