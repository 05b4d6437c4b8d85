#pragma once
// Behaviour-policy exploration (Algorithm 2 step 1, and the baselines of docs/baselines.md):
//   epsilon:  with probability epsilon a uniform action in [-1, 1]^N, else pi(s)  (thesis);
//   gaussian: pi(s) + N(0, sigma^2 I), clipped to [-1, 1]                        (TD3);
//   ou:       pi(s) + x_t, x an Ornstein-Uhlenbeck process, clipped              (DDPG).
// A random warm-up (uniform actions for the first `random_steps` iterations, as TD3 and
// Stable-Baselines3's learning_starts do) comes before any of them.
// Everything draws from the caller's Rng, so a run is reproducible and checkpointable.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/names.hpp"
#include "core/rng.hpp"

namespace cdacn::agent {

enum class Exploration { Epsilon, Gaussian, OrnsteinUhlenbeck };
const Names<Exploration>& exploration_names();  // "epsilon", "gaussian", "ou"
inline Exploration parse_exploration(std::string_view name) {
  return exploration_names().parse(name);
}
inline std::string to_string(Exploration e) { return exploration_names().name(e); }

// Discretised OU process, one per action dimension, towards mean 0:
//   x <- x + theta * (0 - x) * dt + sigma * sqrt(dt) * N(0, 1)
// Lillicrap et al. (2015) use theta 0.15, sigma 0.2 with dt 1 (the default here);
// Stable-Baselines3's class defaults to dt 0.01.
// The step multiplies x by (1 - theta dt), so it is stable only for theta dt <= 2; beyond that
// x grows geometrically and overflows (TrainConfig::validate refuses such a run).
class OrnsteinUhlenbeck {
 public:
  OrnsteinUhlenbeck(std::size_t dim, double theta, double sigma, double dt);
  const std::vector<double>& sample(Rng& rng);  // advances one step, returns x
  void reset() { x_.assign(x_.size(), 0.0); }   // at each episode start
  const std::vector<double>& state() const { return x_; }
  void set_state(std::span<const double> x);  // for checkpoints; Error on a wrong length

 private:
  double theta_, sigma_, dt_;
  std::vector<double> x_;
};

struct ExplorationConfig {
  Exploration kind = Exploration::Epsilon;
  // The thesis's schedule: epsilon falls linearly from eps_start to eps_end over eps_decay
  // iterations, then stays (thesis section VIII).
  double eps_start = 1.0;
  double eps_end = 0.0;
  std::int64_t eps_decay = 100'000;
  double sigma = 0.1;  // gaussian std or OU sigma
  double ou_theta = 0.15;
  double ou_dt = 1.0;
  std::int64_t random_steps = 0;

  double epsilon(std::int64_t t) const;  // epsilon at iteration t
};

// The behaviour action at iteration t given the greedy action `greedy` (already computed by the
// caller only when `needs_policy` said so). Writes into `action`.
class Explorer {
 public:
  Explorer(const ExplorationConfig& cfg, std::size_t action_dim);

  // Whether the action at iteration t with exploration probability `epsilon` needs pi(s); draws
  // the epsilon coin (so the caller must call it exactly once per iteration, before act()).
  bool needs_policy(std::int64_t t, double epsilon, Rng& rng);
  // Uniform action (warm-up or epsilon), or the greedy one with noise added and clipped.
  void act(std::span<const double> greedy, Rng& rng, std::span<double> action);
  void episode_start() { ou_.reset(); }

  OrnsteinUhlenbeck& ou() { return ou_; }

 private:
  ExplorationConfig cfg_;
  OrnsteinUhlenbeck ou_;
  bool random_ = false;  // the last needs_policy() decision was a uniform action
};

}  // namespace cdacn::agent
