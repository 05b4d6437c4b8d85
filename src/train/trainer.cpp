#include "train/trainer.hpp"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>

#include "agent/replay_memory.hpp"
#include "core/allocator.hpp"
#include "core/error.hpp"
#include "core/rng.hpp"
#include "env/registry.hpp"
#include "teach/demonstrations.hpp"
#include "train/batch_tensors.hpp"
#include "train/checkpoint.hpp"

namespace cdacn::train {

namespace fs = std::filesystem;

const char* const kMetricsHeader =
    "iteration,avg_reward,avg_q,eval_return,epsilon,episodes,train_return,critic_loss,"
    "actor_loss,active_fraction,updates";
const char* const kTimingHeader = "iteration,wall_seconds";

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
     << fmt(r.eval.avg_return) << ',' << fmt(r.epsilon) << ',' << r.episodes << ','
     << fmt(r.train_return) << ',' << fmt(r.critic_loss) << ',' << fmt(r.actor_loss) << ','
     << fmt(r.active_fraction) << ',' << r.updates << '\n';
  return os.str();
}

std::vector<double> to_doubles(const torch::Tensor& a) {
  const auto c = a.contiguous().to(torch::kFloat64);
  return {c.data_ptr<double>(), c.data_ptr<double>() + c.numel()};
}

// Means of the learner's statistics between two metrics rows.
// Actor statistics are means over the updates that updated the actor (all of them unless the
// policy is delayed).
struct Accumulator {
  double critic = 0, actor = 0, active = 0, returns = 0;
  std::int64_t updates = 0, actor_updates = 0, episodes = 0;
  void add(const agent::UpdateStats& s) {
    critic += s.critic_loss;
    ++updates;
    if (!s.actor_updated) return;
    actor += s.actor_loss;
    active += s.active_fraction;
    ++actor_updates;
  }
  void fill(MetricsRow& row) const {
    const auto mean = [](double sum, std::int64_t n) {
      return n > 0 ? sum / static_cast<double>(n) : 0.0;
    };
    row.critic_loss = mean(critic, updates);
    row.actor_loss = mean(actor, actor_updates);
    row.active_fraction = mean(active, actor_updates);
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

// One run of Algorithm 2. Everything the loop carries from one iteration to the next is a
// member, so a checkpoint can hold it and a resumed run continues exactly where it stopped.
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
        rng_(static_cast<std::uint64_t>(cfg.seed) ^ 0xa5a5a5a5ULL),
        explorer_(cfg.exploration_config(), static_cast<std::size_t>(env_->spec().action_dim)) {
    env_->rng().reseed(static_cast<std::uint64_t>(cfg.seed));
    begin_episode();
    if (!cfg.demonstrations.empty()) {
      demos_ = teach::read_demonstrations(cfg.demonstrations);
      teach::check_compatible(*demos_, env_->spec());
      demo_fingerprint_ = file_fingerprint(cfg.demonstrations);
    }
    const std::int64_t n = env_->spec().action_dim;
    learner_ = std::make_unique<agent::Learner>(cfg.net_config(obs_.obs_dim(), n),
                                                cfg.learner_config());
  }

  TrainOutcome run(bool resume) {
    const TrainOutcome outcome = cfg_.pixels() ? loop<std::uint8_t>(resume) : loop<float>(resume);
    if (!outcome.finished) return outcome;
    const fs::path model = fs::path(out_) / "model.pt";
    const fs::path tmp = model.string() + ".tmp";
    torch::save(learner_->online(), tmp.string());
    fs::rename(tmp, model);
    remove_checkpoints(out_);
    return outcome;
  }

 private:
  // Starts a training episode, remembering the env's RNG state before the reset and, below,
  // every action of the episode: replaying them rebuilds the env (and frame stack) exactly.
  void begin_episode() {
    episode_rng_ = env_->rng().state();
    episode_actions_.clear();
    obs_.reset();
    explorer_.episode_start();
  }

  // SPEC section 6: the teacher's episodes, replayed in a separate env instance (the training
  // env's state and RNG stay untouched), go into each memory as ordinary transitions.
  template <class T>
  void add_demonstrations(const std::vector<agent::ReplayMemory<T>*>& memories) {
    const auto demo_env = env::make_env(cfg_.env, cfg_.env_settings);
    Observer o(*demo_env, cfg_.pixels(), static_cast<int>(cfg_.frames));
    std::vector<float> action_f(static_cast<std::size_t>(demo_env->spec().action_dim));
    for (const auto& ep : demos_->episodes) {
      std::size_t i = 0;
      teach::replay_episode(
          [&](std::uint64_t seed) {
            o.reset(seed);
            for (auto* m : memories) m->begin_episode(latest_frame<T>(o));
          },
          [&](std::span<const double> a) { return o.step(a); }, ep,
          [&](const env::StepResult& r) {
            const auto& a = ep.actions[i++];
            for (std::size_t k = 0; k < a.size(); ++k) action_f[k] = static_cast<float>(a[k]);
            for (auto* m : memories)
              m->add(action_f, static_cast<float>(r.reward), r.terminated, r.truncated,
                     latest_frame<T>(o));
          });
    }
  }

  double seconds() const {
    return wall_offset_ +
           std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

  void open_outputs(bool append) {
    const auto mode = append ? std::ios::app : std::ios::trunc;
    metrics_.open(fs::path(out_) / "metrics.csv", std::ios::out | mode);
    episodes_.open(fs::path(out_) / "episodes.csv", std::ios::out | mode);
    timing_.open(fs::path(out_) / "timing.csv", std::ios::out | mode);
    if (!metrics_ || !episodes_ || !timing_)
      throw Error("cannot write into output directory '" + out_ + "'");
    if (append) return;
    metrics_ << kMetricsHeader << '\n' << std::flush;
    episodes_ << "episode,iteration,return,length\n" << std::flush;
    timing_ << kTimingHeader << '\n' << std::flush;
  }

  // Everything needed to continue at iteration `next`.
  template <class T>
  void save_checkpoint(const agent::ReplayMemory<T>& replay, std::int64_t next) {
    for (std::ofstream* f : {&metrics_, &episodes_, &timing_}) f->flush();
    const fs::path out(out_);
    nlohmann::json p = {
        {"config", cfg_.to_toml()},
        {"iteration", next},
        {"episode_count", episode_count_},
        {"eval_index", eval_index_},
        {"episode_return", ep_return_},
        {"episode_length", ep_length_},
        {"accumulator", {acc_.critic, acc_.actor, acc_.active, acc_.returns, acc_.updates,
                         acc_.actor_updates, acc_.episodes}},
        {"agent_rng", rng_.state()},
        {"episode_rng", episode_rng_},
        {"episode_actions", episode_actions_},
        {"ou_state", explorer_.ou().state()},
        {"learner_updates", learner_->updates()},
        {"noise_rng", learner_->noise_rng().state()},
        {"wall_seconds", seconds()},
        {"demonstrations_fingerprint", demo_fingerprint_},
        {"files",
         {{"metrics.csv", fs::file_size(out / "metrics.csv")},
          {"episodes.csv", fs::file_size(out / "episodes.csv")},
          {"timing.csv", fs::file_size(out / "timing.csv")}}}};
    write_checkpoint(out, [&](const fs::path& dir) {
      save_learner_state(*learner_, dir / "state.pt");
      std::ofstream replay_file(dir / "replay.bin", std::ios::binary);
      replay.save(replay_file);
      std::ofstream progress(dir / "progress.json");
      progress << p.dump() << '\n';
      if (!progress) throw Error("cannot write " + (dir / "progress.json").string());
    });
  }

  // Restores everything save_checkpoint() wrote; Error (and nothing changed on disk) if the
  // checkpoint does not belong to this run's configuration or cannot be read.
  template <class T>
  void restore(agent::ReplayMemory<T>& replay, const fs::path& dir) {
    nlohmann::json p;
    try {
      std::ifstream is(dir / "progress.json");
      is >> p;
    } catch (const nlohmann::json::exception&) {
      throw Error("checkpoint " + (dir / "progress.json").string() + " is corrupt");
    }
    // Compared as resolved configs, not as text: a checkpoint written before a key existed
    // holds that key's default (e.g. run.channels_last) and still belongs to this run.
    bool same = false;
    try {
      const TrainConfig stored =
          load_recorded_config_text(p.value("config", ""), (dir / "progress.json").string());
      same = stored.to_toml() == cfg_.to_toml();
    } catch (const Error&) {
    }
    if (!same)
      throw Error("checkpoint in " + dir.string() + " was written for another configuration "
                  "(environment, network or settings differ from " + out_ + "/config.toml)");
    load_learner_state(*learner_, dir / "state.pt");
    std::ifstream replay_file(dir / "replay.bin", std::ios::binary);
    replay.load(replay_file);
    try {
      t_ = p.at("iteration");
      episode_count_ = p.at("episode_count");
      eval_index_ = p.at("eval_index");
      ep_return_ = p.at("episode_return");
      ep_length_ = p.at("episode_length");
      const auto& a = p.at("accumulator");
      acc_ = Accumulator{a.at(0).get<double>(),       a.at(1).get<double>(),
                         a.at(2).get<double>(),       a.at(3).get<double>(),
                         a.at(4).get<std::int64_t>(), a.at(5).get<std::int64_t>(),
                         a.at(6).get<std::int64_t>()};
      rng_.set_state(p.at("agent_rng").get<Rng::State>());
      learner_->set_updates(p.at("learner_updates"));
      learner_->noise_rng().set_state(p.at("noise_rng").get<Rng::State>());
      wall_offset_ = p.at("wall_seconds");
      if (p.at("demonstrations_fingerprint").get<std::uint64_t>() != demo_fingerprint_)
        throw Error("the demonstrations file " + cfg_.demonstrations +
                    " changed since the checkpoint was written");
      // The current training episode: same RNG state before its reset, same actions.
      env_->rng().set_state(p.at("episode_rng").get<Rng::State>());
      begin_episode();
      for (const auto& action : p.at("episode_actions")) {
        const auto r = obs_.step(action.get<std::vector<double>>());
        episode_actions_.push_back(action.get<std::vector<double>>());
        if (r.done()) throw Error("the recorded episode ended early");
      }
      explorer_.ou().set_state(p.at("ou_state").get<std::vector<double>>());
      for (const auto& [name, size] : p.at("files").items()) {
        const fs::path f = fs::path(out_) / name;
        const auto bytes = size.template get<std::uintmax_t>();
        if (!fs::exists(f) || fs::file_size(f) < bytes)
          throw Error(name + " is shorter than when the checkpoint was written");
        fs::resize_file(f, bytes);  // drop rows written after it
      }
    } catch (const nlohmann::json::exception& e) {
      throw Error("checkpoint " + (dir / "progress.json").string() + " is malformed: " + e.what());
    } catch (const Error& e) {
      throw Error("cannot resume from " + dir.string() + ": " + e.what());
    }
  }

  template <class T>
  TrainOutcome loop(bool resume) {
    const std::int64_t n = env_->spec().action_dim;
    const std::int64_t stack = cfg_.pixels() ? cfg_.frames : 1;
    agent::ReplayMemory<T> replay(cfg_.replay_capacity, obs_.frame_size(), stack, n);
    typename agent::ReplayMemory<T>::Batch batch;
    // Demonstrations: prefilled into replay (a fresh run; a resumed one has them in its
    // checkpoint) and, with demo_fraction > 0, also kept in a memory of their own that supplies
    // that share of every minibatch.
    std::unique_ptr<agent::ReplayMemory<T>> demo_replay;
    typename agent::ReplayMemory<T>::Batch demo_batch;
    if (demos_ && cfg_.demo_fraction > 0) {
      demo_replay = std::make_unique<agent::ReplayMemory<T>>(
          teach::total_steps(*demos_) + 1, obs_.frame_size(), stack, n);
      add_demonstrations<T>({demo_replay.get()});
    }
    const std::int64_t demo_samples =
        demo_replay ? std::min<std::int64_t>(std::llround(cfg_.demo_fraction * cfg_.batch_size),
                                             cfg_.batch_size - 1)
                    : 0;
    const auto checkpoint = resume ? find_checkpoint(out_) : std::nullopt;
    if (checkpoint) {
      restore(replay, *checkpoint);
    } else {
      if (demos_) add_demonstrations<T>({&replay});
      replay.begin_episode(latest_frame<T>(obs_));
    }
    open_outputs(checkpoint.has_value());
    start_ = std::chrono::steady_clock::now();
    // The untrained policy is the curve's first point (a resumed run has it already).
    if (!checkpoint) evaluate_now(0);

    std::vector<double> action(n), greedy;
    std::vector<float> action_f(n);
    for (; t_ < cfg_.iterations; ++t_) {
      const std::int64_t t = t_;
      // SPEC step 1: epsilon-random or the policy's action (with noise for the baselines).
      const double eps = cfg_.epsilon(t);
      if (explorer_.needs_policy(t, eps, rng_)) greedy = to_doubles(learner_->act(obs_.tensor()));
      explorer_.act(greedy, rng_, action);
      for (std::int64_t i = 0; i < n; ++i) action_f[i] = static_cast<float>(action[i]);

      // Step 2: act and store.
      const env::StepResult r = obs_.step(action);
      if (hooks_.on_step) hooks_.on_step(t, action, r);
      episode_actions_.push_back(action);
      replay.add(action_f, static_cast<float>(r.reward), r.terminated, r.truncated,
                 latest_frame<T>(obs_));
      ep_return_ += r.reward;
      ++ep_length_;
      if (r.done()) {
        episodes_ << episode_count_ << ',' << t + 1 << ',' << fmt(ep_return_) << ','
                  << ep_length_ << '\n';
        ++episode_count_;
        ++acc_.episodes;
        acc_.returns += ep_return_;
        ep_return_ = 0;
        ep_length_ = 0;
        begin_episode();
        replay.begin_episode(latest_frame<T>(obs_));
      }

      // Steps 3-7: sample and update, once replay holds the warm-up.
      std::optional<agent::TrainBatch> tensors;
      if (replay.size() >= cfg_.warmup) {
        replay.sample(rng_, cfg_.batch_size - demo_samples, batch);
        if (demo_samples > 0) {
          demo_replay->sample(rng_, demo_samples, demo_batch);
          batch.append(demo_batch);
        }
        tensors = as_tensors<T>(batch, obs_.pixels(), stack, obs_.obs_dim(), n);
        acc_.add(learner_->update(*tensors));
      }
      // Step 8: hard target copy every C iterations.
      if (cfg_.target_period > 0 && (t + 1) % cfg_.target_period == 0) learner_->sync_target();
      if (hooks_.on_iteration) hooks_.on_iteration(t + 1, *learner_, tensors ? &*tensors : nullptr);

      if ((t + 1) % cfg_.eval_every == 0) evaluate_now(t + 1);
      if (hooks_.on_progress && (t + 1) % 250 == 0)
        hooks_.on_progress(t + 1, seconds(), eps, have_last_ ? &last_ : nullptr);

      const bool stop = hooks_.stop_requested && hooks_.stop_requested(t + 1);
      const bool periodic = cfg_.checkpoint_every > 0 && (t + 1) % cfg_.checkpoint_every == 0;
      if ((stop || periodic) && t + 1 < cfg_.iterations) save_checkpoint(replay, t + 1);
      if (stop && t + 1 < cfg_.iterations) return {false, t + 1, false};
    }
    return {true, t_, false};
  }

  void evaluate_now(std::int64_t iteration) {
    MetricsRow row;
    row.iteration = iteration;
    // Evaluation k >= 1 starts from seed + 1e6 + k - 1; the one at iteration 0 from the same
    // state as the first (both policies meet the same start).
    row.eval = evaluate(*learner_, eval_obs_, cfg_.eval_steps,
                        static_cast<std::uint64_t>(cfg_.seed) + 1'000'000 + eval_index_);
    if (iteration > 0) ++eval_index_;
    row.epsilon = cfg_.epsilon(iteration);
    row.episodes = episode_count_;
    acc_.fill(row);
    row.updates = learner_->updates();
    row.wall_seconds = seconds();
    metrics_ << csv_row(row) << std::flush;
    episodes_ << std::flush;
    timing_ << row.iteration << ',' << fmt(row.wall_seconds) << '\n' << std::flush;
    acc_ = Accumulator{};
    last_ = row;
    have_last_ = true;
    if (hooks_.on_eval) hooks_.on_eval(row);
  }

  const TrainConfig& cfg_;
  std::string out_;
  const TrainHooks& hooks_;
  std::unique_ptr<env::Env> env_, eval_env_;
  Observer obs_, eval_obs_;
  Rng rng_;
  agent::Explorer explorer_;
  std::unique_ptr<agent::Learner> learner_;
  std::ofstream metrics_, episodes_, timing_;

  // The loop's state (what a checkpoint holds besides networks, optimisers and replay).
  std::int64_t t_ = 0;  // next iteration
  std::int64_t episode_count_ = 0, eval_index_ = 0, ep_length_ = 0;
  double ep_return_ = 0;
  Accumulator acc_;
  Rng::State episode_rng_{};
  std::vector<std::vector<double>> episode_actions_;
  double wall_offset_ = 0;
  std::optional<teach::Demonstrations> demos_;
  std::uint64_t demo_fingerprint_ = 0;
  std::chrono::steady_clock::time_point start_;
  MetricsRow last_;
  bool have_last_ = false;
};

}  // namespace

EvalResult evaluate(agent::Learner& learner, Observer& o, std::int64_t steps,
                    std::uint64_t seed) {
  o.reset(seed);
  EvalResult e;
  double reward = 0, q = 0, episode_return = 0, returns = 0;
  std::vector<double> action;
  for (std::int64_t i = 0; i < steps; ++i) {
    const auto out = learner.act_and_value(o.tensor());
    q += out.q.item<double>();
    action = to_doubles(out.action);
    const auto r = o.step(action);
    reward += r.reward;
    episode_return += r.reward;
    if (r.done()) {
      ++e.episodes;
      returns += episode_return;
      episode_return = 0;
      o.reset();
    }
  }
  e.avg_reward = reward / static_cast<double>(steps);
  e.avg_q = q / static_cast<double>(steps);
  e.avg_return = e.episodes > 0 ? returns / static_cast<double>(e.episodes)
                                : std::numeric_limits<double>::quiet_NaN();
  return e;
}

void configure_compute(const TrainConfig& config) {
  keep_freed_memory();
  torch::set_num_threads(config.resolved_threads());
}

TrainOutcome train(const TrainConfig& config, const std::string& out_dir,
                   const TrainHooks& hooks) {
  config.validate();
  prepare_output_dir(out_dir);
  configure_compute(config);
  torch::manual_seed(static_cast<std::uint64_t>(config.seed));
  write_file_atomically(fs::path(out_dir) / "config.toml", config.to_toml());
  Run run(config, out_dir, hooks);
  return run.run(false);
}

TrainOutcome resume(const std::string& run_dir, const TrainHooks& hooks) {
  const fs::path cfg_path = fs::path(run_dir) / "config.toml";
  if (!fs::is_directory(run_dir)) throw Error("run directory '" + run_dir + "' does not exist");
  if (!fs::exists(cfg_path))
    throw Error("'" + run_dir + "' is not a run directory (no config.toml)");
  const TrainConfig config = load_recorded_config(cfg_path.string());
  config.validate();
  if (fs::exists(fs::path(run_dir) / "model.pt")) return {true, config.iterations, true};
  find_checkpoint(run_dir);  // a corrupt checkpoint is an error before anything is touched
  configure_compute(config);
  torch::manual_seed(static_cast<std::uint64_t>(config.seed));
  Run run(config, run_dir, hooks);
  return run.run(true);
}

LoadedRun load_run(const std::string& run_dir) {
  const fs::path cfg_path = fs::path(run_dir) / "config.toml";
  const fs::path model = fs::path(run_dir) / "model.pt";
  if (!fs::exists(cfg_path)) throw Error("no config.toml in run directory '" + run_dir + "'");
  if (!fs::exists(model)) throw Error("no model.pt in run directory '" + run_dir + "'");
  LoadedRun r;
  r.config = load_recorded_config(cfg_path.string());
  r.config.validate();
  configure_compute(r.config);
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
