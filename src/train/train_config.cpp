#include "train/train_config.hpp"

#include <atomic>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <thread>

#include "core/error.hpp"
#include "env/registry.hpp"
#include "teach/demonstrations.hpp"

namespace cdacn::train {

namespace {
std::vector<std::string> env_names() {
  std::vector<std::string> names;
  for (const auto& e : env::registered_envs()) names.push_back(e.name);
  return names;
}
}  // namespace

const Names<Observation>& observation_names() {
  static const Names<Observation> names(
      "observation", {{"state", Observation::State}, {"pixels", Observation::Pixels}});
  return names;
}

// The declaration order is the order of config.toml. Every key added after cdacn first recorded
// configs carries its legacy value (.legacy, legacy_values()): the value that reads an older
// config as what it ran. That is the default for all of them but agent.torso_update, which was
// "summed" then, and run.learner, which was LibTorch's (the fused learner rounds differently).
// (run.channels_last is the exception the other way: runs from before it were NCHW, but a
// config without it has always read as the default, true, which differs from NCHW only in the
// last bits; kept so.) A key without one is required in a recorded config.
ParamSet TrainConfig::params() {
  ParamSet p("training");
  const std::int64_t big = 1'000'000'000'000;
  agent::LearnerConfig& l = learner;
  agent::ExplorationConfig& x = exploration;
  p.choice("run.env", run.env, env_names(), "environment")
      .choice("run.observation", run.observation, observation_names(), "observation kind")
      .integer("run.seed", run.seed, 0, big, "seed of networks, exploration, replay and envs")
      .integer("run.iterations", run.iterations, 1, big, "training iterations (env steps)")
      .integer("run.eval_every", run.eval_every, 1, big, "iterations between evaluations")
      .integer("run.eval_steps", run.eval_steps, 1, big, "greedy steps per evaluation")
      .integer("run.threads", run.threads, 0, 256,
               "torch intra-op threads (0: 1 for state, 2 for pixels)")
      .choice("run.precision", l.precision, agent::precision_names(),
              "fp32 (the thesis), or bf16 autocast of conv/linear layers (faster, lower precision)")
      .legacy("fp32")
      .choice("run.learner", l.implementation, agent::implementation_names(),
              "update code: auto (the fused learner where it is faster), libtorch, fused")
      .legacy("libtorch")
      .boolean("run.channels_last", net.channels_last,
               "conv torso in channels-last layout (faster; rounds differently from NCHW)")
      .legacy("true")
      .integer("run.checkpoint_every", run.checkpoint_every, 0, big,
               "iterations between checkpoints (0: only when stopped)")
      .legacy("10000")
      .choice("agent.rule", l.rule, agent::actor_rule_names(), "actor update rule (eq. 2-5)")
      .boolean("agent.consolidated", net.consolidated, "one shared torso (C-DACN) or two (DACN)")
      .choice("agent.routing", net.routing, nn::routing_names(),
              "which losses train a shared torso")
      .choice("agent.torso_update", l.torso_update, agent::torso_update_names(),
              "shared torso: an actor and a critic Adam step (thesis), or one Adam on the sum")
      .legacy("summed")
      .real("agent.gamma", l.gamma, 0.0, 1.0, "discount")
      .real("agent.actor_lr", l.actor_lr, 1e-12, 1.0, "actor Adam learning rate (beta)")
      .real("agent.critic_lr", l.critic_lr, 1e-12, 1.0, "critic Adam learning rate (alpha)")
      .integer("agent.batch_size", replay.batch_size, 1, 65536, "minibatch size b")
      .integer("agent.target_period", l.target_period, 0, big,
               "hard target copy every C iterations (0: none)")
      .integer("agent.replay_capacity", replay.capacity, 1, 100'000'000, "replay transitions")
      .integer("agent.warmup", replay.warmup, 1, big, "replay transitions before the first update")
      .real("agent.eps_start", x.eps_start, 0.0, 1.0, "initial exploration probability")
      .real("agent.eps_end", x.eps_end, 0.0, 1.0, "final exploration probability")
      .integer("agent.eps_decay", x.eps_decay, 1, big, "iterations of linear epsilon decay")
      .real("agent.secant_min_step", l.guards.secant_min_step, 1e-9, 1.0,
            "S rule: smallest |a - pi|")
      .real("agent.td_min_norm", l.guards.td_min_norm, 0.0, 1.0,
            "TD rule: ||a - pi|| below which 0")
      .integer("agent.frames", net.frames, 1, 16, "stacked frames (pixels)")
      .real("agent.leaky_slope", net.leaky_slope, 0.0, 1.0, "leaky ReLU negative slope")
      .integer("agent.features", net.features, 1, 65536, "torso output width")
      .legacy("256")
      .integer("agent.head_hidden", net.head_hidden, 1, 65536, "hidden width of each head")
      .legacy("128")
      .choice("agent.exploration", x.kind, agent::exploration_names(),
              "behaviour noise: epsilon-random, pi + Gaussian, pi + Ornstein-Uhlenbeck")
      .legacy("epsilon")
      .real("agent.noise_sigma", x.sigma, 0.0, 10.0, "Gaussian std or OU sigma")
      .legacy("0.1")
      .real("agent.ou_theta", x.ou_theta, 0.0, 10.0, "OU mean-reversion rate")
      .legacy("0.15")
      .real("agent.ou_dt", x.ou_dt, 1e-6, 10.0, "OU time step")
      .legacy("1")
      .integer("agent.random_steps", x.random_steps, 0, big, "uniform-random actions first")
      .legacy("0")
      .real("agent.tau", l.tau, 0.0, 1.0, "soft target update rate (0: off)")
      .legacy("0")
      .boolean("agent.twin_critics", net.twin_critics, "two critics, clipped double-Q target")
      .legacy("false")
      .integer("agent.policy_delay", l.policy_delay, 1, 1'000'000,
               "actor update every d critic updates")
      .legacy("1")
      .real("agent.target_noise", l.target_noise, 0.0, 10.0, "target-policy smoothing std (0: off)")
      .legacy("0")
      .real("agent.target_noise_clip", l.target_noise_clip, 0.0, 10.0, "smoothing noise clip")
      .legacy("0.5")
      .real("agent.critic_weight_decay", l.critic_weight_decay, 0.0, 1.0, "critic L2 penalty")
      .legacy("0")
      .real("agent.action_l2", l.action_l2, 0.0, 100.0,
            "actor loss + c/2 ||pi(s)||^2, away from the tanh bound (0: off, the thesis)")
      .legacy("0")
      .real("agent.demo_fraction", replay.demo_fraction, 0.0, 0.99,
            "share of each minibatch drawn from the demonstrations (0: prefill only)")
      .legacy("0");
  return p;
}

void TrainConfig::set(const std::string& key, const std::string& value) {
  if (key == "run.demonstrations") {  // a path: the one free-text setting
    // Absolute, so a resumed run (from any working directory) reads the same file.
    run.demonstrations =
        value.empty() ? value : std::filesystem::absolute(value).lexically_normal().string();
    return;
  }
  if (key.rfind("env.", 0) == 0) {
    if (key.size() == 4) throw Error("empty environment setting name in '" + key + "'");
    env_settings.emplace_back(key.substr(4), value);
    return;
  }
  params().set(key, value);
}

void TrainConfig::validate() const {
  if (replay.warmup < replay.batch_size)
    throw Error("agent.warmup (" + std::to_string(replay.warmup) +
                ") must be >= agent.batch_size (" + std::to_string(replay.batch_size) + ")");
  if (learner.target_period == 0 && learner.tau == 0)
    throw Error(
        "agent.target_period = 0 and agent.tau = 0: the target networks would never "
        "update (set one of them)");
  // Replay holds at most replay_capacity transitions, so a larger warm-up is never reached
  // and the agent would never update.
  if (replay.warmup > replay.capacity)
    throw Error("agent.warmup (" + std::to_string(replay.warmup) +
                ") must be <= agent.replay_capacity (" + std::to_string(replay.capacity) +
                "): replay would never hold the warm-up, so nothing would be learned");
  // The OU step x <- (1 - theta dt) x + sigma sqrt(dt) N(0, 1) (agent/exploration.hpp) is
  // stable for |1 - theta dt| <= 1, i.e. 0 <= theta dt <= 2 (theta dt = 0 or 2: a random walk,
  // whose spread grows like sqrt(t)). Beyond 2 the noise grows geometrically, by |1 - theta dt|
  // per step, overflows within a few hundred steps and stops the run with a non-finite action.
  if (exploration.kind == agent::Exploration::OrnsteinUhlenbeck &&
      exploration.ou_theta * exploration.ou_dt > 2)
    throw Error("agent.ou_theta * agent.ou_dt must be <= 2 for agent.exploration = \"ou\", got " +
                format_real(exploration.ou_theta) + " * " + format_real(exploration.ou_dt) + " = " +
                format_real(exploration.ou_theta * exploration.ou_dt) +
                ": the OU noise x <- (1 - theta dt) x + sigma sqrt(dt) N(0, 1) would grow without "
                "bound");
  const env::EnvSpec spec = env::env_spec(run.env, env_settings);  // Error for bad env.* settings
  if (!run.demonstrations.empty()) {
    teach::check_compatible(teach::read_demonstrations(run.demonstrations), spec);
  } else if (replay.demo_fraction > 0) {
    throw Error("agent.demo_fraction > 0 needs run.demonstrations (a teacher file)");
  }
}

agent::LearnerConfig TrainConfig::learner_config() const {
  agent::LearnerConfig c = learner;
  c.seed = static_cast<std::uint64_t>(run.seed) ^ 0x5eed5eedULL;
  return c;
}

nn::NetConfig TrainConfig::net_config(std::int64_t obs_dim, std::int64_t action_dim) const {
  nn::NetConfig c = net;
  c.pixels = pixels();
  c.obs_dim = obs_dim;
  c.action_dim = action_dim;
  return c;
}

int TrainConfig::resolved_threads() const {
  if (run.threads > 0) return static_cast<int>(run.threads);
  return pixels() ? 2 : 1;
}

int TrainConfig::threads_used() const {
  // More threads than cores only makes every parallel region wait for the ones not running
  // (256 threads on 2 cores crawl): at most one per core. The recorded config keeps
  // run.threads as given, so a resumed run resolves it the same way on the same machine.
  const int wanted = resolved_threads();
  const unsigned cores = std::thread::hardware_concurrency();  // 0: unknown
  if (cores == 0 || wanted <= static_cast<int>(cores)) return wanted;
  static std::atomic<bool> noted{false};
  if (!noted.exchange(true))
    std::cerr << "cdacn: note: run.threads = " << wanted << " is more than the " << cores
              << " cores of this machine; using " << cores << " threads\n";
  return static_cast<int>(cores);
}

agent::Variant TrainConfig::variant() const {
  agent::Variant v;
  // Twin critics make it TD3; soft targets or noise exploration with one critic DDPG.
  if (net.twin_critics)
    v.algorithm = agent::Algorithm::TD3;
  else if (learner.tau > 0 || exploration.kind != agent::Exploration::Epsilon)
    v.algorithm = agent::Algorithm::DDPG;
  v.consolidated = net.consolidated;
  v.rule = learner.rule;
  // One Adam over the summed gradient is another algorithm than the thesis's C-DACN; it only
  // differs where both losses train the shared torso.
  v.summed = agent::shared_torso_trained_by_both(net) &&
             learner.torso_update == agent::TorsoUpdate::Summed;
  return v;
}

namespace {
// One TOML value: strings quoted, reals in their shortest exact form (always with a '.' or an
// exponent, so TOML reads them back as floats).
std::string toml_text(const nlohmann::json& v) {
  if (v.is_string()) {
    std::string out = "\"";
    for (char ch : v.get<std::string>()) {
      if (ch == '"' || ch == '\\') out += '\\';
      out += ch;
    }
    return out + "\"";
  }
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  if (v.is_number_integer()) return std::to_string(v.get<std::int64_t>());
  std::string r = format_real(v.get<double>());
  if (r.find_first_of(".en") == std::string::npos) r += ".0";
  return r;
}

void toml_section(std::ostringstream& os, const std::string& name,
                  const std::vector<std::pair<std::string, nlohmann::json>>& items) {
  os << "\n[" << name << "]\n";
  for (const auto& [k, v] : items) os << k << " = " << toml_text(v) << "\n";
}
}  // namespace

std::string TrainConfig::to_toml() const {
  TrainConfig copy = *this;
  std::vector<std::pair<std::string, nlohmann::json>> runt, agent, envt;
  const ParamSet ps = copy.params();
  const nlohmann::json values = ps.to_json();
  for (const auto& p : ps.params()) {
    const std::string name = p.name.substr(p.name.find('.') + 1);
    (p.name.rfind("run.", 0) == 0 ? runt : agent).emplace_back(name, values[p.name]);
  }
  // The environment's full resolved settings, not only the overrides.
  if (!run.demonstrations.empty()) runt.emplace_back("demonstrations", run.demonstrations);
  const env::EnvSpec spec = env::env_spec(run.env, env_settings);  // outlives the loop below
  for (const auto& [key, value] : spec.config.items()) envt.emplace_back(key, value);
  std::ostringstream os;
  os << "# cdacn training configuration (" << variant().to_string() << ")\n";
  toml_section(os, "run", runt);
  toml_section(os, "agent", agent);
  toml_section(os, "env", envt);
  return os.str();
}

std::string key_table_markdown() {
  TrainConfig defaults;
  const ParamSet ps = defaults.params();
  const auto cell = [](std::string text) {  // a '|' would end the cell
    std::string out;
    for (char ch : text) out += ch == '|' ? std::string("\\|") : std::string(1, ch);
    return out;
  };
  std::ostringstream os;
  os << "| key | default | values | meaning |\n|---|---|---|---|\n";
  for (const auto& p : ps.params())
    os << "| `" << p.name << "` | `" << ps.get(p.name) << "` | " << cell(ps.range(p.name)) << " | "
       << cell(p.doc) << " |\n";
  os << "| `run.demonstrations` | `\"\"` | a path | teacher file prefilling replay "
        "(docs/teachers.md) |\n";
  return os.str();
}

const Overrides& legacy_values() {
  static const Overrides values = [] {
    TrainConfig defaults;
    const ParamSet keys = defaults.params();  // outlives the loop below
    Overrides v;
    for (const auto& p : keys.params())
      if (p.legacy) v.emplace_back(p.name, *p.legacy);
    return v;
  }();
  return values;
}

}  // namespace cdacn::train
