#include "train/train_config.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

#include <toml++/toml.h>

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

// The declaration order is the order of config.toml.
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
      .choice("run.learner", l.implementation, agent::implementation_names(),
              "update code: auto (the fused state learner where it applies), libtorch, fused")
      .boolean("run.channels_last", net.channels_last,
               "conv torso in channels-last layout (faster; rounds differently from NCHW)")
      .integer("run.checkpoint_every", run.checkpoint_every, 0, big,
               "iterations between checkpoints (0: only when stopped)")
      .choice("agent.rule", l.rule, agent::actor_rule_names(), "actor update rule (eq. 2-5)")
      .boolean("agent.consolidated", net.consolidated, "one shared torso (C-DACN) or two (DACN)")
      .choice("agent.routing", net.routing, nn::routing_names(),
              "which losses train a shared torso")
      .choice("agent.torso_update", l.torso_update, agent::torso_update_names(),
              "shared torso: an actor and a critic Adam step (thesis), or one Adam on the sum")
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
      .real("agent.td_min_norm", l.guards.td_min_norm, 0.0, 1.0, "TD rule: ||a - pi|| below which 0")
      .integer("agent.frames", net.frames, 1, 16, "stacked frames (pixels)")
      .real("agent.leaky_slope", net.leaky_slope, 0.0, 1.0, "leaky ReLU negative slope")
      .integer("agent.features", net.features, 1, 65536, "torso output width")
      .integer("agent.head_hidden", net.head_hidden, 1, 65536, "hidden width of each head")
      .choice("agent.exploration", x.kind, agent::exploration_names(),
              "behaviour noise: epsilon-random, pi + Gaussian, pi + Ornstein-Uhlenbeck")
      .real("agent.noise_sigma", x.sigma, 0.0, 10.0, "Gaussian std or OU sigma")
      .real("agent.ou_theta", x.ou_theta, 0.0, 10.0, "OU mean-reversion rate")
      .real("agent.ou_dt", x.ou_dt, 1e-6, 10.0, "OU time step")
      .integer("agent.random_steps", x.random_steps, 0, big, "uniform-random actions first")
      .real("agent.tau", l.tau, 0.0, 1.0, "soft target update rate (0: off)")
      .boolean("agent.twin_critics", net.twin_critics, "two critics, clipped double-Q target")
      .integer("agent.policy_delay", l.policy_delay, 1, 1'000'000,
               "actor update every d critic updates")
      .real("agent.target_noise", l.target_noise, 0.0, 10.0, "target-policy smoothing std (0: off)")
      .real("agent.target_noise_clip", l.target_noise_clip, 0.0, 10.0, "smoothing noise clip")
      .real("agent.critic_weight_decay", l.critic_weight_decay, 0.0, 1.0, "critic L2 penalty")
      .real("agent.action_l2", l.action_l2, 0.0, 100.0,
            "actor loss + c/2 ||pi(s)||^2, away from the tanh bound (0: off, the thesis)")
      .real("agent.demo_fraction", replay.demo_fraction, 0.0, 0.99,
            "share of each minibatch drawn from the demonstrations (0: prefill only)");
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
    throw Error("agent.warmup (" + std::to_string(replay.warmup) + ") must be >= agent.batch_size (" +
                std::to_string(replay.batch_size) + ")");
  if (learner.target_period == 0 && learner.tau == 0)
    throw Error("agent.target_period = 0 and agent.tau = 0: the target networks would never "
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
  if (net.twin_critics) v.algorithm = agent::Algorithm::TD3;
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
  os << "| `run.demonstrations` | `\"\"` | a path | teacher file prefilling replay (docs/teachers.md) |\n";
  return os.str();
}

std::vector<std::string> preset_names() {
  return {"quick", "pendulum-state", "acrobot-state", "acrobot-pixels", "bounce-state",
          "bounce-pixels", "ddpg", "td3"};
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

namespace {
namespace fs = std::filesystem;

// What a TOML value is, as TOML calls it: "a string", "an integer", "an array", ...
std::string toml_type(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a float";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    case toml::node_type::date: return "a date";
    case toml::node_type::time: return "a time";
    case toml::node_type::date_time: return "a date-time";
    case toml::node_type::none: break;
  }
  return "nothing";
}

// A scalar TOML value as the text ParamSet::set parses (floats in their shortest exact form);
// nullopt for an array, a table or a date/time.
std::optional<std::string> toml_scalar_text(const toml::node& node) {
  if (auto s = node.as_string()) return s->get();
  if (auto i = node.as_integer()) return std::to_string(i->get());
  if (auto f = node.as_floating_point()) return format_real(f->get());
  if (auto b = node.as_boolean()) return std::string(b->get() ? "true" : "false");
  return std::nullopt;
}

// Whether a TOML value has the type a key of `kind` takes: an integer for an integer key, an
// integer or a float for a real key, a boolean for a boolean key, a string for the others.
bool type_fits(const toml::node& node, ParamSet::Kind kind) {
  switch (kind) {
    case ParamSet::Kind::Real: return node.is_integer() || node.is_floating_point();
    case ParamSet::Kind::Integer: return node.is_integer();
    case ParamSet::Kind::Boolean: return node.is_boolean();
    case ParamSet::Kind::Choice: return node.is_string();
  }
  return false;
}

// Whether the text of a string value would have been valid without its quotes.
bool would_fit_unquoted(const std::string& text, ParamSet::Kind kind) {
  if (kind == ParamSet::Kind::Boolean) return text == "true" || text == "false";
  const char* end = text.data() + text.size();
  if (kind == ParamSet::Kind::Integer) {
    std::int64_t v = 0;
    const auto r = std::from_chars(text.data(), end, v);
    return !text.empty() && r.ec == std::errc() && r.ptr == end;
  }
  if (kind == ParamSet::Kind::Real) {
    double v = 0;
    const auto r = std::from_chars(text.data(), end, v);
    return !text.empty() && r.ec == std::errc() && r.ptr == end;
  }
  return false;
}

// Throws Error "<where>: ..." unless the value has the key's type; `values` (such as
// "S|TD|G|H") is added to the expected type when given.
void check_type(const toml::node& node, ParamSet::Kind kind, const std::string& where,
                const std::string& values = "") {
  if (type_fits(node, kind)) return;
  const std::optional<std::string> text = toml_scalar_text(node);
  if (!text)
    throw Error(where + ": expected a number, string or boolean, got " + toml_type(node) +
                " (this key takes " + kind_text(kind) + ")");
  std::string shown = *text;
  if (node.is_string()) shown = "\"" + shown + "\"";
  else if (node.is_floating_point() && shown.find_first_of(".ein") == std::string::npos)
    shown += ".0";  // as it was written: 3000.0, not 3000
  std::string msg = where + ": " + shown + " is " + toml_type(node) + ", not " + kind_text(kind) +
                    (values.empty() ? "" : " (one of " + values + ")");
  if (node.is_string() && would_fit_unquoted(*text, kind)) msg += " (drop the quotes)";
  throw Error(msg);
}

// The kind of each setting of environment `name`, from the types of its resolved config
// (ParamSet::to_json writes reals as floats, integers as integers). Empty if the environment
// cannot give its spec: its settings are then checked as text only, by the environment.
std::map<std::string, ParamSet::Kind> env_setting_kinds(const std::string& name) {
  std::map<std::string, ParamSet::Kind> kinds;
  try {
    const env::EnvSpec spec = env::env_spec(name);  // outlives the loop below
    for (const auto& [key, value] : spec.config.items()) {
      if (value.is_boolean()) kinds[key] = ParamSet::Kind::Boolean;
      else if (value.is_number_integer()) kinds[key] = ParamSet::Kind::Integer;
      else if (value.is_number()) kinds[key] = ParamSet::Kind::Real;
      else if (value.is_string()) kinds[key] = ParamSet::Kind::Choice;
    }
  } catch (const Error&) {
    kinds.clear();
  }
  return kinds;
}

// Applies every key of a parsed config (`path` names its source in errors). Each value must
// have its key's TOML type. [env] comes last, so its settings are typed by the environment
// that [run] chose.
void apply_toml(TrainConfig& base, const toml::table& root, const std::string& path) {
  for (const auto& [section_key, section] : root) {
    const std::string section_name(section_key.str());
    if (!section.is_table() ||
        (section_name != "run" && section_name != "agent" && section_name != "env"))
      throw Error("config " + path + ": unknown table '" + section_name +
                  "' (known: [run], [agent], [env])");
  }
  for (const char* section_name : {"run", "agent", "env"}) {
    const toml::table* table = root[section_name].as_table();
    if (!table) continue;
    const bool env_table = std::string_view(section_name) == "env";
    const auto env_kinds =
        env_table ? env_setting_kinds(base.run.env) : std::map<std::string, ParamSet::Kind>{};
    for (const auto& [key, value] : *table) {
      const std::string dotted = std::string(section_name) + "." + std::string(key.str());
      const std::string where = "config " + path + " line " +
                                std::to_string(value.source().begin.line) + " (" + dotted + ")";
      try {
        if (env_table) {
          const auto it = env_kinds.find(std::string(key.str()));
          // An unknown env key is left to the environment (TrainConfig::validate names it).
          if (it != env_kinds.end()) check_type(value, it->second, where);
          else if (!toml_scalar_text(value)) check_type(value, ParamSet::Kind::Choice, where);
        } else if (dotted == "run.demonstrations") {
          check_type(value, ParamSet::Kind::Choice, where);  // a path
        } else {
          const ParamSet params = base.params();
          const ParamSet::Kind kind = params.kind(dotted);  // Error for an unknown key
          check_type(value, kind, where,
                     kind == ParamSet::Kind::Choice ? params.range(dotted) : std::string());
        }
        base.set(dotted, *toml_scalar_text(value));
      } catch (const Error& e) {
        const std::string msg = e.what();
        throw Error(msg.rfind("config ", 0) == 0 ? msg : where + ": " + msg);
      }
    }
  }
}

template <class Parse>
toml::table parse_or_throw(Parse&& parse, const std::string& path) {
  try {
    return parse();
  } catch (const toml::parse_error& e) {
    const auto& src = e.source();
    std::string what(e.description());
    if (src.begin.line > 0)
      throw Error("config " + path + " line " + std::to_string(src.begin.line) + ": " + what);
    throw Error("config " + path + ": " + what);
  }
}

// The text of a config file, which must be a readable regular file (a directory, a device or
// a FIFO is an error, never read as an empty config).
std::string read_config_file(const std::string& path) {
  const std::string name = "config file '" + path + "'";
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (st.type() == fs::file_type::not_found) throw Error(name + " does not exist");
  if (ec) throw Error("cannot read " + name + ": " + ec.message());
  if (fs::is_directory(st)) throw Error(name + " is a directory, not a TOML file");
  if (!fs::is_regular_file(st)) throw Error(name + " is not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot read " + name + ": " + std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw Error("cannot read " + name + ": read error");
  return text.str();
}

toml::table parse_config_file(const std::string& path) {
  const std::string text = read_config_file(path);
  return parse_or_throw([&] { return toml::parse(text, path); }, path);
}

bool legacy_key(const std::string& key) {
  for (const auto& [k, v] : legacy_values())
    if (k == key) return true;
  return false;
}

bool recorded(const toml::table& root, const std::string& dotted) {
  const auto dot = dotted.find('.');
  const auto* section = root[dotted.substr(0, dot)].as_table();
  return section && section->contains(dotted.substr(dot + 1));
}

// Sets the legacy value of every key the recorded config lacks, before its own keys apply.
void apply_legacy_values(TrainConfig& base, const toml::table& root) {
  for (const auto& [key, value] : legacy_values())
    if (!recorded(root, key)) base.set(key, value);
}
}  // namespace

const Overrides& legacy_values() {
  // Every key added after the first recorded format (cdacn's first TOML config), with the value
  // that reads an older config as what it ran: the defaults, which reproduce what ran before
  // the key existed, except agent.torso_update, which was "summed" then, and run.learner, which
  // was LibTorch's (the fused learner rounds differently). (run.channels_last is
  // the exception the other way: runs from before it were NCHW, but a config without it has
  // always read as the default, true, which differs from NCHW only in the last bits; kept so.)
  static const Overrides values{
      {"run.checkpoint_every", "10000"},  {"run.channels_last", "true"},
      {"run.precision", "fp32"},          {"agent.torso_update", "summed"},
      {"run.learner", "libtorch"},
      {"agent.features", "256"},          {"agent.head_hidden", "128"},
      {"agent.exploration", "epsilon"},   {"agent.noise_sigma", "0.1"},
      {"agent.ou_theta", "0.15"},         {"agent.ou_dt", "1"},
      {"agent.random_steps", "0"},        {"agent.tau", "0"},
      {"agent.twin_critics", "false"},    {"agent.policy_delay", "1"},
      {"agent.target_noise", "0"},        {"agent.target_noise_clip", "0.5"},
      {"agent.critic_weight_decay", "0"}, {"agent.demo_fraction", "0"},
      {"agent.action_l2", "0"}};
  return values;
}

TrainConfig resolve_config(const std::string& preset_name, const std::string& config_path,
                           const Overrides& overrides) {
  TrainConfig cfg = preset(preset_name);
  if (!config_path.empty()) load_toml(cfg, config_path);
  for (const auto& [key, value] : overrides) cfg.set(key, value);
  cfg.validate();
  return cfg;
}

void load_toml(TrainConfig& base, const std::string& path) {
  apply_toml(base, parse_config_file(path), path);
}

void load_toml_text(TrainConfig& base, const std::string& text, const std::string& name) {
  apply_toml(base, parse_or_throw([&] { return toml::parse(text, name); }, name), name);
}

namespace {
// A recorded config lists every key to_toml() writes: every [run] and [agent] key but those
// with a legacy value (and run.demonstrations, written only when set), and every setting of
// its environment. Anything less was not written by cdacn, or was cut short.
TrainConfig recorded_config(const toml::table& root, const std::string& name) {
  if (root.empty()) throw Error("config " + name + " is empty (not a recorded run configuration)");
  const auto missing = [&](const std::string& key) {
    return Error("config " + name + ": " + key + " is missing (a recorded run configuration " +
                 "lists every key; this one is incomplete)");
  };
  TrainConfig c;
  const ParamSet keys = c.params();  // outlives the loop below
  for (const auto& p : keys.params())
    if (!recorded(root, p.name) && !legacy_key(p.name)) throw missing(p.name);
  apply_legacy_values(c, root);
  apply_toml(c, root, name);
  for (const auto& [key, kind] : env_setting_kinds(c.run.env))
    if (!recorded(root, "env." + key)) throw missing("env." + key);
  return c;
}
}  // namespace

TrainConfig load_recorded_config(const std::string& path) {
  return recorded_config(parse_config_file(path), path);
}

TrainConfig load_recorded_config_text(const std::string& text, const std::string& name) {
  return recorded_config(parse_or_throw([&] { return toml::parse(text, name); }, name), name);
}

}  // namespace cdacn::train
