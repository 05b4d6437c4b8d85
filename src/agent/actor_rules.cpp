#include "agent/actor_rules.hpp"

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

torch::Tensor actor_direction(ActorRule rule, const RuleInputs& in, const RuleGuards& g) {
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
