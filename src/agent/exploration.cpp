#include "agent/exploration.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace cdacn::agent {

const Names<Exploration>& exploration_names() {
  static const Names<Exploration> names("exploration", {{"epsilon", Exploration::Epsilon},
                                                        {"gaussian", Exploration::Gaussian},
                                                        {"ou", Exploration::OrnsteinUhlenbeck}});
  return names;
}

double ExplorationConfig::epsilon(std::int64_t t) const {
  if (t >= eps_decay) return eps_end;
  return eps_start +
         (eps_end - eps_start) * static_cast<double>(t) / static_cast<double>(eps_decay);
}

OrnsteinUhlenbeck::OrnsteinUhlenbeck(std::size_t dim, double theta, double sigma, double dt)
    : theta_(theta), sigma_(sigma), dt_(dt), x_(dim, 0.0) {
  if (!(theta >= 0 && std::isfinite(theta)) || !(sigma >= 0 && std::isfinite(sigma)) ||
      !(dt > 0 && std::isfinite(dt)))
    throw Error("OU noise needs theta >= 0, sigma >= 0 and dt > 0");
}

const std::vector<double>& OrnsteinUhlenbeck::sample(Rng& rng) {
  const double scale = sigma_ * std::sqrt(dt_);
  for (double& x : x_) x += -theta_ * x * dt_ + scale * rng.normal();
  return x_;
}

void OrnsteinUhlenbeck::set_state(std::span<const double> x) {
  if (x.size() != x_.size())
    throw Error("OU noise state has " + std::to_string(x.size()) + " values, expected " +
                std::to_string(x_.size()));
  x_.assign(x.begin(), x.end());
}

Explorer::Explorer(const ExplorationConfig& cfg, std::size_t action_dim)
    : cfg_(cfg), ou_(action_dim, cfg.ou_theta, cfg.sigma, cfg.ou_dt) {}

bool Explorer::needs_policy(std::int64_t t, double epsilon, Rng& rng) {
  if (t < cfg_.random_steps)
    random_ = true;
  else if (cfg_.kind == Exploration::Epsilon)
    random_ = rng.uniform() < epsilon;
  else
    random_ = false;
  return !random_;
}

void Explorer::act(std::span<const double> greedy, Rng& rng, std::span<double> action) {
  if (random_) {
    for (auto& a : action) a = rng.uniform(-1.0, 1.0);
    return;
  }
  if (greedy.size() != action.size()) throw Error("explorer: greedy action has the wrong size");
  switch (cfg_.kind) {
    case Exploration::Epsilon: std::copy(greedy.begin(), greedy.end(), action.begin()); return;
    case Exploration::Gaussian:
      for (std::size_t i = 0; i < action.size(); ++i)
        action[i] = std::clamp(greedy[i] + cfg_.sigma * rng.normal(), -1.0, 1.0);
      return;
    case Exploration::OrnsteinUhlenbeck: {
      const auto& x = ou_.sample(rng);
      for (std::size_t i = 0; i < action.size(); ++i)
        action[i] = std::clamp(greedy[i] + x[i], -1.0, 1.0);
      return;
    }
  }
}

}  // namespace cdacn::agent
