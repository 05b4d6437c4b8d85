#include "train/presets.hpp"

#include <algorithm>

#include "core/error.hpp"
#include "train/config_file.hpp"

namespace cdacn::train {

std::vector<std::string> preset_names() {
  return {"quick",        "pendulum-state", "acrobot-state", "acrobot-pixels",
          "bounce-state", "bounce-pixels",  "ddpg",          "td3"};
}

void apply_baseline(TrainConfig& c, const std::string& name) {
  if (name != "ddpg" && name != "td3")
    throw Error("unknown baseline '" + name + "' (known: ddpg, td3)");
  c.learner.rule = agent::ActorRule::Gradient;
  c.net.consolidated = false;  // separate actor and critic networks, as both papers
  c.learner.target_period = 0;
  c.exploration.eps_start = 0;
  c.exploration.eps_end = 0;
  c.exploration.random_steps = 1'000;  // TD3 paper: 1,000 purely exploratory steps on small tasks
  c.replay.warmup = std::max<std::int64_t>(c.replay.warmup, 1'000);
  if (name == "ddpg") {  // Lillicrap et al. 2015
    c.exploration.kind = agent::Exploration::OrnsteinUhlenbeck;
    c.exploration.sigma = 0.2;
    c.exploration.ou_theta = 0.15;
    c.exploration.ou_dt = 1.0;
    c.learner.tau = 0.001;
  } else {  // Fujimoto et al. 2018
    c.exploration.kind = agent::Exploration::Gaussian;
    c.exploration.sigma = 0.1;
    c.learner.tau = 0.005;
    c.net.twin_critics = true;
    c.learner.policy_delay = 2;
    c.learner.target_noise = 0.2;
    c.learner.target_noise_clip = 0.5;
  }
}

namespace {
// DDPG and TD3 on Pendulum-v1: the algorithm's switches (apply_baseline) on RL Zoo's tuned
// Pendulum-v1 step sizes, discount and batch, with both papers' 400-300 networks
// (docs/baselines.md).
TrainConfig baseline_preset(const std::string& name) {
  TrainConfig c;
  c.run.env = "pendulum";
  c.run.iterations = 20'000;
  c.run.eval_every = 1'000;
  c.run.eval_steps = 1'000;  // 5 episodes of 200 steps
  c.learner.gamma = 0.98;
  c.learner.actor_lr = 1e-3;
  c.learner.critic_lr = 1e-3;
  c.replay.batch_size = 100;
  c.replay.capacity = 200'000;
  // state -> 400 (torso) -> 300 (head) -> output, the critic taking the action at its second
  // layer as in DDPG.
  c.net.features = 400;
  c.net.head_hidden = 300;
  apply_baseline(c, name);
  // DDPG's paper steps the actor ten times more slowly than the critic (1e-4 vs 1e-3). With
  // RL Zoo's 1e-3 for both, one seed in five saturated its tanh actor at +-1 within the first
  // 1,000 updates and never recovered (docs/baselines.md).
  if (name == "ddpg") c.learner.actor_lr = 1e-4;
  return c;
}
}  // namespace

TrainConfig preset(const std::string& name) {
  TrainConfig c;  // the thesis's hyper-parameters
  if (name == "acrobot-state") return c;
  if (name == "acrobot-pixels") {
    c.run.observation = Observation::Pixels;
    return c;
  }
  if (name == "bounce-state" || name == "bounce-pixels") {
    c.run.env = "bounce";
    c.run.observation = name == "bounce-pixels" ? Observation::Pixels : Observation::State;
    return c;
  }
  if (name == "quick" || name == "pendulum-state") {
    // Pendulum-v1 from its state with the G rule (the deterministic policy gradient), with
    // step sizes and horizon suited to it; learns within minutes on two cores.
    c.run.env = "pendulum";
    c.learner.rule = agent::ActorRule::Gradient;
    c.learner.gamma = 0.98;
    c.learner.actor_lr = 1e-4;
    c.learner.critic_lr = 1e-3;
    c.learner.target_period = 200;
    c.exploration.eps_decay = 10'000;
    c.exploration.eps_end = 0.05;
    c.replay.warmup = 1'000;
    c.replay.batch_size = 64;
    c.run.iterations = name == "quick" ? 15'000 : 30'000;
    c.run.eval_every = 1'000;
    c.run.eval_steps = 1'000;
    return c;
  }
  if (name == "ddpg" || name == "td3") return baseline_preset(name);
  std::string known;
  for (const auto& n : preset_names()) known += (known.empty() ? "" : ", ") + n;
  throw Error("unknown preset '" + name + "' (known: " + known + ")");
}

agent::Variant baseline_variant(const std::string& name) {
  if (name == "ddpg") return {.algorithm = agent::Algorithm::DDPG, .consolidated = false};
  if (name == "td3") return {.algorithm = agent::Algorithm::TD3, .consolidated = false};
  throw Error("unknown baseline '" + name + "' (known: ddpg, td3)");
}

TrainConfig config_for(const agent::Variant& variant, TrainConfig c) {
  if (variant.algorithm != agent::Algorithm::Thesis)
    apply_baseline(c, variant.algorithm == agent::Algorithm::DDPG ? "ddpg" : "td3");
  c.net.consolidated = variant.consolidated;
  c.learner.rule = variant.rule;
  if (variant.summed) c.learner.torso_update = agent::TorsoUpdate::Summed;
  if (c.variant() != variant)  // "-summed" without a shared torso
    throw Error("variant '" + variant.to_string() +
                "' has no configuration (-summed needs a consolidated network)");
  return c;
}

TrainConfig resolve_config(const std::string& preset_name, const std::string& config_path,
                           const Overrides& overrides) {
  TrainConfig cfg = preset(preset_name);
  if (!config_path.empty()) load_toml(cfg, config_path);
  for (const auto& [key, value] : overrides) cfg.set(key, value);
  cfg.validate();
  return cfg;
}

}  // namespace cdacn::train
