#include "bench/bench.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <thread>

#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include "agent/learner.hpp"
#include "agent/replay_memory.hpp"
#include "core/error.hpp"
#include "core/rng.hpp"
#include "core/subprocess.hpp"
#include "env/registry.hpp"
#include "nn/layer_shapes.hpp"
#include "train/batch_tensors.hpp"
#include "train/observer.hpp"
#include "train/presets.hpp"
#include "train/trainer.hpp"

namespace cdacn::bench {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

// env_rates() stores a digest of the observations here, so they cannot be optimised away.
volatile std::uint64_t g_env_sink = 0;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void check_counts(std::int64_t iterations, int repeats) {
  if (iterations < 1) throw Error("bench: iterations must be >= 1");
  if (repeats < 1) throw Error("bench: repeats must be >= 1");
}

std::int64_t obs_dim_of(const train::TrainConfig& c) {
  return static_cast<std::int64_t>(env::env_spec(c.run.env, c.env_settings).observation.size());
}

std::int64_t action_dim_of(const train::TrainConfig& c) {
  return env::env_spec(c.run.env, c.env_settings).action_dim;
}

// A replay memory of `n` transitions of random frames (uniform bytes) or states (standard
// normal), uniform actions and normal rewards, in episodes of 200 transitions.
template <class T>
agent::ReplayMemory<T> filled_memory(std::int64_t n, std::int64_t frame_size, std::int64_t stack,
                                     std::int64_t action_dim) {
  agent::ReplayMemory<T> m(n, frame_size, stack, action_dim);
  Rng rng(7);
  std::vector<T> frame(static_cast<std::size_t>(frame_size));
  std::vector<float> action(static_cast<std::size_t>(action_dim));
  const auto refill = [&] {
    for (T& x : frame) {
      if constexpr (std::is_same_v<T, std::uint8_t>)
        x = static_cast<T>(rng.below(256));
      else
        x = static_cast<T>(rng.normal());
    }
  };
  refill();
  m.begin_episode(frame);
  for (std::int64_t i = 0; i < n; ++i) {
    refill();
    for (float& a : action) a = static_cast<float>(rng.uniform(-1.0, 1.0));
    const bool end = (i + 1) % 200 == 0;
    m.add(action, static_cast<float>(rng.normal()), false, end, frame);
    if (end) m.begin_episode(frame);
  }
  return m;
}

}  // namespace

train::TrainConfig variant_config(const std::string& env, const std::string& observation,
                                  const std::string& variant) {
  train::TrainConfig c;
  c.run.env = env;
  c.run.observation = train::observation_names().parse(observation);
  const auto v = agent::Variant::try_parse(variant);
  if (!v)
    throw Error("unknown variant '" + variant +
                "' (known: C-DACN-<rule> or DACN-<rule> with rule S, TD, G or H; DDPG, C-DDPG, "
                "TD3, C-TD3; -summed after a consolidated one)");
  c = train::config_for(*v, c);
  c.validate();
  return c;
}

double median(std::vector<double> v) {
  if (v.empty()) throw Error("median of no samples");
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 == 1 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

// The replay memory and learner of one SyntheticLearner; T is the frame element type.
struct SyntheticLearner::State {
  virtual ~State() = default;
  virtual void iteration() = 0;
};

namespace {
template <class T>
struct SyntheticState : SyntheticLearner::State {
  SyntheticState(const train::TrainConfig& cfg, std::int64_t memory)
      : c(cfg),
        obs_dim(obs_dim_of(cfg)),
        n(action_dim_of(cfg)),
        stack(cfg.pixels() ? cfg.net.frames : 1),
        replay(filled_memory<T>(memory, cfg.pixels() ? env::kPixelCount : obs_dim, stack, n)),
        learner(cfg.net_config(obs_dim, n), cfg.learner_config()) {}

  void iteration() override {
    replay.sample(rng, 1, batch);  // a stored observation to act on
    learner.act(train::as_tensors<T>(batch, c.pixels(), stack, obs_dim, n).obs);
    replay.sample(rng, c.replay.batch_size, batch);
    learner.update(train::as_tensors<T>(batch, c.pixels(), stack, obs_dim, n));
    if (c.learner.target_period > 0 && ++t % c.learner.target_period == 0) learner.sync_target();
  }

  train::TrainConfig c;
  std::int64_t obs_dim, n, stack, t = 0;
  agent::ReplayMemory<T> replay;
  agent::Learner learner;
  typename agent::ReplayMemory<T>::Batch batch;
  Rng rng{11};
};
}  // namespace

SyntheticLearner::SyntheticLearner(const train::TrainConfig& c, std::int64_t memory) {
  if (memory < c.replay.batch_size)
    throw Error("bench: the replay memory must hold at least a batch");
  if (c.pixels())
    s_ = std::make_unique<SyntheticState<std::uint8_t>>(c, memory);
  else
    s_ = std::make_unique<SyntheticState<float>>(c, memory);
}

SyntheticLearner::~SyntheticLearner() = default;

void SyntheticLearner::run(std::int64_t iterations) {
  for (std::int64_t i = 0; i < iterations; ++i) s_->iteration();
}

std::vector<double> learner_rates(const train::TrainConfig& c, std::int64_t iterations, int repeats,
                                  std::int64_t memory) {
  check_counts(iterations, repeats);
  SyntheticLearner learner(c, memory);
  learner.run(5);  // warm-up: first-call allocations, oneDNN primitive creation
  std::vector<double> rates;
  for (int r = 0; r < repeats; ++r) {
    const auto start = Clock::now();
    learner.run(iterations);
    rates.push_back(static_cast<double>(iterations) / seconds_since(start));
  }
  return rates;
}

std::vector<double> training_rates(const train::TrainConfig& base, std::int64_t iterations,
                                   int repeats) {
  check_counts(iterations, repeats);
  train::TrainConfig c = base;
  c.run.iterations = iterations;
  c.run.eval_every = iterations;
  c.run.eval_steps = 1;
  c.exploration.eps_start = c.exploration.eps_end = 0;
  c.exploration.random_steps = 0;
  c.replay.warmup = c.replay.batch_size;
  c.run.checkpoint_every = 0;
  if (iterations <= c.replay.warmup)
    throw Error("bench: training iterations (" + std::to_string(iterations) +
                ") must be more than the warm-up of one batch (" + std::to_string(c.replay.warmup) +
                ")");
  std::vector<double> rates;
  for (int r = 0; r < repeats; ++r) {
    const fs::path dir = fs::temp_directory_path() /
                         ("cdacn-bench-" + std::to_string(::getpid()) + "-" + std::to_string(r));
    fs::remove_all(dir);
    // Timed from the end of the warm-up (the first update) to the final evaluation: the
    // warm-up's iterations update nothing, and counting them made short runs look faster than
    // the learner (docs/benchmarks.md, "Training against the synthetic learner").
    const std::int64_t warmup = c.replay.warmup;
    Clock::time_point first_update{}, end{};
    train::TrainHooks hooks;
    hooks.on_iteration = [&](std::int64_t done, agent::Learner&, const agent::TrainBatch*) {
      if (done == warmup) first_update = Clock::now();
    };
    hooks.on_eval = [&](const train::MetricsRow&) { end = Clock::now(); };
    try {
      train::train(c, dir.string(), hooks);
    } catch (...) {
      fs::remove_all(dir);
      throw;
    }
    fs::remove_all(dir);
    rates.push_back(static_cast<double>(iterations - warmup) /
                    std::chrono::duration<double>(end - first_update).count());
  }
  return rates;
}

std::vector<double> act_latency_us(const train::TrainConfig& c, int calls, int repeats) {
  check_counts(calls, repeats);
  const auto env = env::make_env(c.run.env, c.env_settings);
  train::Observer obs(*env, c.pixels(), static_cast<int>(c.net.frames));
  obs.reset(0);
  agent::Learner learner(c.net_config(obs.obs_dim(), env->spec().action_dim), c.learner_config());
  const torch::Tensor x = obs.tensor();
  for (int i = 0; i < 10; ++i) learner.act(x);
  std::vector<double> out;
  for (int r = 0; r < repeats; ++r) {
    const auto start = Clock::now();
    for (int i = 0; i < calls; ++i) learner.act(x);
    out.push_back(1e6 * seconds_since(start) / calls);
  }
  return out;
}

std::vector<double> env_rates(const std::string& name, bool render, std::int64_t steps,
                              int repeats) {
  check_counts(steps, repeats);
  const auto env = env::make_env(name);
  env->reset(0);
  const auto dim = static_cast<std::size_t>(env->spec().action_dim);
  constexpr std::size_t kTable = 4096;  // a power of two: the index wraps with a mask
  Rng rng(12345);
  std::vector<double> actions(kTable * dim);
  for (double& a : actions) a = rng.uniform(-1.0, 1.0);
  std::vector<float> state(env->spec().observation.size());
  std::vector<std::uint8_t> frame(env::kPixelCount);
  std::uint64_t sink = 0;  // digest of the observations, stored in g_env_sink
  std::vector<double> rates;
  std::size_t i = 0;
  for (int r = 0; r < repeats; ++r) {
    const auto start = Clock::now();
    for (std::int64_t k = 0; k < steps; ++k) {
      const auto res = env->step({&actions[i * dim], dim});
      i = (i + 1) & (kTable - 1);
      if (render) {
        env->render_gray(frame);
        sink += frame[static_cast<std::size_t>(k) % frame.size()];
      } else {
        env->observe(state);
        sink += static_cast<std::uint64_t>(state[0] > 0);
      }
      if (res.done()) env->reset();
    }
    rates.push_back(static_cast<double>(steps) / seconds_since(start));
  }
  g_env_sink = sink;
  return rates;
}

double replay_bytes_per_transition(const train::TrainConfig& c, std::int64_t capacity) {
  const std::int64_t n = action_dim_of(c);
  const std::int64_t bytes =
      c.pixels() ? agent::ReplayMemory<std::uint8_t>::bytes_for(capacity, env::kPixelCount,
                                                                c.net.frames, n)
                 : agent::ReplayMemory<float>::bytes_for(capacity, obs_dim_of(c), 1, n);
  return static_cast<double>(bytes) / static_cast<double>(capacity);
}

Reference parse_reference_output(const std::string& text) {
  Reference r;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    r.why = "the reference printed no JSON result";
    return r;
  }
  if (!j.is_object()) {
    r.why = "the reference's result is not a JSON object";
    return r;
  }
  if (j.contains("error") && j["error"].is_string()) {
    r.why = j["error"].get<std::string>();
    return r;
  }
  const auto rates = j.find("iterations_per_second");
  if (rates == j.end() || !rates->is_array() || rates->empty()) {
    r.why = "the reference's result has no iterations_per_second";
    return r;
  }
  for (const auto& x : *rates) {
    if (!x.is_number() || !std::isfinite(x.get<double>()) || x.get<double>() <= 0) {
      r.why = "the reference's iterations_per_second holds a value that is not a positive number";
      r.rates.clear();
      return r;
    }
    r.rates.push_back(x.get<double>());
  }
  r.version = j.value("torch", "");
  r.available = true;
  return r;
}

bool reference_supports(const train::TrainConfig& c) {
  return c.learner.precision == agent::Precision::FP32 && !c.net.twin_critics &&
         c.learner.tau == 0 && c.learner.policy_delay == 1 && c.learner.target_noise == 0 &&
         c.learner.critic_weight_decay == 0 && c.net.routing == nn::TorsoRouting::Both &&
         c.net.features == 256 && c.net.head_hidden == 128 && c.replay.batch_size == 32 &&
         c.net.frames == 4;
}

Reference run_reference(const std::string& python, const std::string& script,
                        const train::TrainConfig& c, std::int64_t obs_dim, std::int64_t action_dim,
                        std::int64_t iterations, int repeats) {
  check_counts(iterations, repeats);
  Reference r;
  if (!reference_supports(c)) {
    r.why = "the reference implements the thesis's variants in fp32 only (not " +
            c.variant().to_string() +
            (c.learner.precision == agent::Precision::FP32
                 ? ""
                 : " in " + agent::to_string(c.learner.precision)) +
            ")";
    return r;
  }
  if (python.find('/') != std::string::npos && !fs::exists(python)) {
    r.why = "no Python interpreter at " + python;
    return r;
  }
  if (!fs::exists(script)) {
    r.why = "no reference script at " + script;
    return r;
  }
  const std::vector<std::string> argv = {
      python,
      script,
      "--observation",
      train::to_string(c.run.observation),
      "--arch",
      c.net.consolidated ? "consolidated" : "separate",
      "--rule",
      agent::to_string(c.learner.rule),
      "--torso-update",
      agent::shared_torso_in_both_optimizers(c.net, c.learner.torso_update) ? "two-adam" : "summed",
      "--obs-dim",
      std::to_string(obs_dim),
      "--action-dim",
      std::to_string(action_dim),
      "--threads",
      std::to_string(c.resolved_threads()),
      "--iterations",
      std::to_string(iterations),
      "--repeats",
      std::to_string(repeats),
      "--target-period",
      std::to_string(c.learner.target_period > 0 ? c.learner.target_period : 512)};
  // Its output and errors as one text (a traceback ends it), without a time limit: the
  // reference runs as long as the measurement takes.
  ProgramOptions options;
  options.timeout_seconds = 0;
  options.merge_error = true;
  ProgramResult ran;
  try {
    ran = run_program(argv, options);
  } catch (const Error& e) {
    r.why = "cannot start " + python + ": " + e.what();
    return r;
  }
  std::string out = std::move(ran.out);
  // The result is the last line; anything before it (warnings) is ignored.
  while (!out.empty() && out.back() == '\n') out.pop_back();
  const std::size_t newline = out.find_last_of('\n');
  const std::string last = newline == std::string::npos ? out : out.substr(newline + 1);
  r = parse_reference_output(last);
  if (!r.available && ran.exit_code != 0 && r.why.rfind("the reference printed no JSON", 0) == 0)
    r.why = "the reference failed: " + (last.empty() ? "no output" : last);
  return r;
}

double iteration_flops(const train::TrainConfig& c, std::int64_t obs_dim, std::int64_t action_dim) {
  // Multiply-adds per sample of each part of the networks, from the layer shapes the network
  // is built with (src/nn/layer_shapes.hpp). The parts are identical copies when there are
  // several torsos, so one is counted and multiplied below. A twin critic (TD3) is not
  // counted: the figure is that of the single-critic iteration.
  const auto parts = nn::layer_shapes(c.net_config(obs_dim, action_dim));
  const nn::PartShape& torso_part = nn::find_part(parts, "torso");
  const double torso = static_cast<double>(torso_part.macs());
  const double first = static_cast<double>(torso_part.layers.front().macs());
  const double actor = static_cast<double>(nn::find_part(parts, "actor").macs());
  const double critic = static_cast<double>(nn::find_part(parts, "critic").macs());
  const double torsos = c.net.consolidated ? 1 : 2;  // forward passes through torsos per batch
  // A shared torso trained by both losses with two Adam updates is backpropagated once per loss.
  const bool two_backwards = agent::shared_torso_in_both_optimizers(c.net, c.learner.torso_update);
  const double torso_backwards = two_backwards ? 2 : torsos;
  const double per_sample =
      2 * (torsos * torso + actor + critic)                          // target and online forward
      + (agent::needs_q_at_pi(c.learner.rule) ? critic : 0)          // Q(s, pi(s))
      + (agent::needs_action_gradient(c.learner.rule) ? critic : 0)  // dQ/da at pi
      + 2 * (actor + critic)                    // weight and input gradients of the heads
      + torso_backwards * (2 * torso - first);  // torso gradients (no input gradient)
  return 2 * (per_sample * static_cast<double>(c.replay.batch_size) + torso + actor);  // + act
}

std::string machine_description() {
  std::string model = "unknown CPU";
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpuinfo, line)) {
    if (line.rfind("model name", 0) == 0 && line.find(':') != std::string::npos) {
      model = line.substr(line.find(':') + 2);
      break;
    }
  }
  return model + ", " + std::to_string(std::thread::hardware_concurrency()) + " cores";
}

}  // namespace cdacn::bench
