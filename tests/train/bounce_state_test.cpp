// Bounce from state (docs/results.md, "Bounce from state: which observation a state network
// learns from"): what the bounce-state preset's untrained networks do with the default state
// observation (env.state_blocks = counts) and with the 32 block codes every earlier run saw.
// Measured: with either, the untrained actor's action is nearly constant (the layers' biases),
// so the paddle drifts to a side wall within the first evaluation and stays there most of it
// (seeds 0-2: counts 92-96% of the steps, codes 85-97%). The drift at initialisation is
// therefore not what held the codes back; what the new observation changes is what training
// can learn from it (3 of 3 seeds learn with counts at 30k iterations, 0 of 3 with codes).
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "agent/learner.hpp"
#include "env/bounce/bounce.hpp"
#include "env/registry.hpp"
#include "train/presets.hpp"

namespace cdacn::train {
namespace {

struct Untrained {
  double at_wall = 0;   // share of the steps with the paddle against a side wall
  double mean_abs = 0;  // mean |a| of the greedy actions
};

// One evaluation's worth (2,000 greedy steps) of the preset's untrained actor at `seed`.
Untrained untrained_policy(const std::string& blocks, std::uint64_t seed) {
  TrainConfig c = preset("bounce-state");
  c.set("env.state_blocks", blocks);
  auto env = env::make_env("bounce", c.env_settings);
  const auto& cfg = static_cast<const env::Bounce&>(*env).config();
  const auto n = static_cast<std::int64_t>(env->spec().observation.size());
  torch::manual_seed(seed);  // as the trainer seeds the networks
  agent::Learner learner(c.net_config(n, 1), c.learner_config());
  env->reset(seed);
  std::vector<float> obs(static_cast<std::size_t>(n));
  Untrained u;
  const int steps = 2000;
  const double left = cfg.paddle_width / 2 + 1e-6, right = cfg.width - cfg.paddle_width / 2 - 1e-6;
  for (int t = 0; t < steps; ++t) {
    env->observe(obs);
    const torch::Tensor a = learner.act(torch::from_blob(obs.data(), {1, n}, torch::kFloat32));
    const double action = a.item<double>();
    u.mean_abs += std::abs(action) / steps;
    env->step(std::vector<double>{action});
    const double paddle = env->physical_state()[4];
    u.at_wall += (paddle <= left || paddle >= right) ? 1.0 / steps : 0.0;
  }
  return u;
}

TEST(BounceState, TheUntrainedActorParksThePaddleAtAWallWithEitherObservation) {
  EXPECT_EQ(env::make_env("bounce")->spec().observation.size(), 7u);  // counts, the default
  for (const std::uint64_t seed : {0, 1, 2}) {
    for (const std::string blocks : {"counts", "codes"}) {
      const Untrained u = untrained_policy(blocks, seed);
      const std::string what = blocks + " seed " + std::to_string(seed);
      EXPECT_GT(u.at_wall, 0.8) << what;    // measured 0.85-0.97
      EXPECT_LT(u.mean_abs, 0.25) << what;  // measured 0.05-0.19: a small, steady push
    }
  }
}

}  // namespace
}  // namespace cdacn::train
