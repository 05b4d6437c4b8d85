#include "train/trainer.hpp"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "agent/replay_memory.hpp"
#include "core/error.hpp"
#include "core/rng.hpp"
#include "env/registry.hpp"

namespace cdacn::train {

namespace fs = std::filesystem;

const char* const kMetricsHeader =
    "iteration,avg_reward,avg_q,epsilon,episodes,train_return,critic_loss,actor_loss,"
    "active_fraction,updates,wall_seconds";

void prepare_output_dir(const std::string& dir) {
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) throw Error("output path '" + dir + "' is not a directory");
    if (!fs::is_empty(dir, ec))
      throw Error("output directory '" + dir + "' already exists and is not empty (refusing to "
                  "overwrite; choose another --out)");
    return;
  }
  fs::create_directories(dir, ec);
  if (ec) throw Error("cannot create output directory '" + dir + "': " + ec.message());
}

namespace {

void write_file_atomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream os(tmp, std::ios::binary);
    os << text;
    if (!os) throw Error("cannot write " + tmp.string());
  }
  fs::rename(tmp, path);
}

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

std::string csv_row(const MetricsRow& r) {
  std::ostringstream os;
  os << r.iteration << ',' << fmt(r.eval.avg_reward) << ',' << fmt(r.eval.avg_q) << ','
     << fmt(r.epsilon) << ',' << r.episodes << ',' << fmt(r.train_return) << ','
     << fmt(r.critic_loss) << ',' << fmt(r.actor_loss) << ',' << fmt(r.active_fraction) << ','
     << r.updates << ',' << fmt(r.wall_seconds) << '\n';
  return os.str();
}

std::vector<double> to_doubles(const torch::Tensor& a) {
  const auto c = a.contiguous().to(torch::kFloat64);
  return {c.data_ptr<double>(), c.data_ptr<double>() + c.numel()};
}

// Means of the learner's statistics between two metrics rows.
struct Accumulator {
  double critic = 0, actor = 0, active = 0, returns = 0;
  std::int64_t updates = 0, episodes = 0;
  void add(const agent::UpdateStats& s) {
    critic += s.critic_loss;
    actor += s.actor_loss;
    active += s.active_fraction;
    ++updates;
  }
  void fill(MetricsRow& row) const {
    const double n = updates > 0 ? static_cast<double>(updates) : 1.0;
    row.critic_loss = critic / n;
    row.actor_loss = actor / n;
    row.active_fraction = active / n;
    // NaN (printed "nan") when no training episode ended since the last row: 0 is a return.
    row.train_return = episodes > 0 ? returns / static_cast<double>(episodes)
                                    : std::numeric_limits<double>::quiet_NaN();
  }
};

template <class T>
std::span<const T> latest_frame(const Observer& o) {
  if constexpr (std::is_same_v<T, std::uint8_t>) return o.latest_pixels();
  else return o.latest_state();
}

template <class T>
agent::TrainBatch as_tensors(typename agent::ReplayMemory<T>::Batch& b, const Observer& o,
                             std::int64_t frames, std::int64_t action_dim) {
  const std::int64_t n = b.size;
  const auto dtype = std::is_same_v<T, std::uint8_t> ? torch::kUInt8 : torch::kFloat32;
  const std::vector<std::int64_t> shape =
      o.pixels() ? std::vector<std::int64_t>{n, frames, env::kPixelSize, env::kPixelSize}
                 : std::vector<std::int64_t>{n, o.obs_dim()};
  agent::TrainBatch t;
  t.obs = torch::from_blob(b.obs.data(), shape, dtype);
  t.next_obs = torch::from_blob(b.next_obs.data(), shape, dtype);
  t.action = torch::from_blob(b.action.data(), {n, action_dim}, torch::kFloat32);
  t.reward = torch::from_blob(b.reward.data(), {n, 1}, torch::kFloat32);
  t.terminated = torch::from_blob(b.terminated.data(), {n, 1}, torch::kFloat32);
  return t;
}

class Run {
 public:
  Run(const TrainConfig& cfg, const std::string& out, const TrainHooks& hooks)
      : cfg_(cfg),
        out_(out),
        hooks_(hooks),
        env_(env::make_env(cfg.env, cfg.env_settings)),
        eval_env_(env::make_env(cfg.env, cfg.env_settings)),
        obs_(*env_, cfg.pixels(), static_cast<int>(cfg.frames)),
        eval_obs_(*eval_env_, cfg.pixels(), static_cast<int>(cfg.frames)),
        rng_(static_cast<std::uint64_t>(cfg.seed) ^ 0xa5a5a5a5ULL) {
    obs_.reset(static_cast<std::uint64_t>(cfg.seed));
    const std::int64_t n = env_->spec().action_dim;
    learner_ = std::make_unique<agent::Learner>(cfg.net_config(obs_.obs_dim(), n),
                                                cfg.learner_config());
  }

  void run() {
    if (cfg_.pixels()) loop<std::uint8_t>();
    else loop<float>();
    const fs::path model = fs::path(out_) / "model.pt";
    const fs::path tmp = model.string() + ".tmp";
    torch::save(learner_->online(), tmp.string());
    fs::rename(tmp, model);
  }

 private:
  template <class T>
  void loop() {
    const std::int64_t n = env_->spec().action_dim;
    const std::int64_t stack = cfg_.pixels() ? cfg_.frames : 1;
    agent::ReplayMemory<T> replay(cfg_.replay_capacity, obs_.frame_size(), stack, n);
    typename agent::ReplayMemory<T>::Batch batch;
    replay.begin_episode(latest_frame<T>(obs_));

    std::ofstream metrics(fs::path(out_) / "metrics.csv");
    std::ofstream episodes(fs::path(out_) / "episodes.csv");
    if (!metrics || !episodes) throw Error("cannot write into output directory '" + out_ + "'");
    metrics << kMetricsHeader << '\n' << std::flush;
    episodes << "episode,iteration,return,length\n";

    const auto start = std::chrono::steady_clock::now();
    const auto seconds = [&] {
      return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    };
    std::vector<double> action(n);
    std::vector<float> action_f(n);
    Accumulator acc;
    double ep_return = 0;
    std::int64_t ep_length = 0, episode_count = 0, eval_index = 0;
    MetricsRow last;
    bool have_last = false;

    for (std::int64_t t = 0; t < cfg_.iterations; ++t) {
      // SPEC step 1: epsilon-random or the policy's action.
      const double eps = cfg_.epsilon(t);
      if (rng_.uniform() < eps) {
        for (auto& a : action) a = rng_.uniform(-1.0, 1.0);
      } else {
        action = to_doubles(learner_->act(obs_.tensor()));
      }
      for (std::int64_t i = 0; i < n; ++i) action_f[i] = static_cast<float>(action[i]);

      // Step 2: act and store.
      const env::StepResult r = obs_.step(action);
      replay.add(action_f, static_cast<float>(r.reward), r.terminated, r.truncated,
                 latest_frame<T>(obs_));
      ep_return += r.reward;
      ++ep_length;
      if (r.done()) {
        episodes << episode_count << ',' << t + 1 << ',' << fmt(ep_return) << ',' << ep_length
                 << '\n';
        ++episode_count;
        ++acc.episodes;
        acc.returns += ep_return;
        ep_return = 0;
        ep_length = 0;
        obs_.reset();
        replay.begin_episode(latest_frame<T>(obs_));
      }

      // Steps 3-7: sample and update, once replay holds the warm-up.
      if (replay.size() >= cfg_.warmup) {
        replay.sample(rng_, cfg_.batch_size, batch);
        acc.add(learner_->update(as_tensors<T>(batch, obs_, stack, n)));
      }
      // Step 8: hard target copy every C iterations.
      if ((t + 1) % cfg_.target_period == 0) learner_->sync_target();

      if ((t + 1) % cfg_.eval_every == 0) {
        MetricsRow row;
        row.iteration = t + 1;
        row.eval = evaluate(*learner_, eval_obs_, cfg_.eval_steps,
                            static_cast<std::uint64_t>(cfg_.seed) + 1'000'000 + eval_index++);
        row.epsilon = cfg_.epsilon(t + 1);
        row.episodes = episode_count;
        acc.fill(row);
        row.updates = learner_->updates();
        row.wall_seconds = seconds();
        metrics << csv_row(row) << std::flush;
        episodes << std::flush;
        acc = Accumulator{};
        last = row;
        have_last = true;
        if (hooks_.on_eval) hooks_.on_eval(row);
      }
      if (hooks_.on_progress && (t + 1) % 250 == 0)
        hooks_.on_progress(t + 1, seconds(), eps, have_last ? &last : nullptr);
    }
  }

  const TrainConfig& cfg_;
  std::string out_;
  const TrainHooks& hooks_;
  std::unique_ptr<env::Env> env_, eval_env_;
  Observer obs_, eval_obs_;
  Rng rng_;
  std::unique_ptr<agent::Learner> learner_;
};

}  // namespace

EvalResult evaluate(agent::Learner& learner, Observer& o, std::int64_t steps,
                    std::uint64_t seed) {
  o.reset(seed);
  EvalResult e;
  double reward = 0, q = 0;
  std::vector<double> action;
  for (std::int64_t i = 0; i < steps; ++i) {
    const auto out = learner.act_and_value(o.tensor());
    q += out.q.item<double>();
    action = to_doubles(out.action);
    const auto r = o.step(action);
    reward += r.reward;
    if (r.done()) {
      ++e.episodes;
      o.reset();
    }
  }
  e.avg_reward = reward / static_cast<double>(steps);
  e.avg_q = q / static_cast<double>(steps);
  return e;
}

void train(const TrainConfig& config, const std::string& out_dir, const TrainHooks& hooks) {
  config.validate();
  prepare_output_dir(out_dir);
  torch::set_num_threads(config.resolved_threads());
  torch::manual_seed(static_cast<std::uint64_t>(config.seed));
  write_file_atomically(fs::path(out_dir) / "config.toml", config.to_toml());
  Run run(config, out_dir, hooks);
  run.run();
}

LoadedRun load_run(const std::string& run_dir) {
  const fs::path cfg_path = fs::path(run_dir) / "config.toml";
  const fs::path model = fs::path(run_dir) / "model.pt";
  if (!fs::exists(cfg_path)) throw Error("no config.toml in run directory '" + run_dir + "'");
  if (!fs::exists(model)) throw Error("no model.pt in run directory '" + run_dir + "'");
  LoadedRun r;
  load_toml(r.config, cfg_path.string());
  r.config.validate();
  torch::set_num_threads(r.config.resolved_threads());  // before any tensor work
  const auto env = env::make_env(r.config.env, r.config.env_settings);
  const std::int64_t obs_dim = static_cast<std::int64_t>(env->spec().observation.size());
  r.learner = std::make_unique<agent::Learner>(
      r.config.net_config(obs_dim, env->spec().action_dim), r.config.learner_config());
  try {
    torch::load(r.learner->online(), model.string());
  } catch (const c10::Error& e) {
    std::string what = e.what_without_backtrace();
    throw Error("cannot load " + model.string() + ": " + what.substr(0, what.find('\n')));
  }
  return r;
}

}  // namespace cdacn::train
