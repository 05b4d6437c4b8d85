#include "train/trainer.hpp"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "core/allocator.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_io.hpp"
#include "core/hash.hpp"
#include "core/rng.hpp"
#include "core/run_lock.hpp"
#include "env/registry.hpp"
#include "teach/demonstrations.hpp"
#include "train/checkpoint.hpp"
#include "train/config_file.hpp"
#include "train/evaluation.hpp"
#include "train/experience.hpp"
#include "train/loop_state.hpp"
#include "train/tensorboard.hpp"

namespace cdacn::train {

namespace fs = std::filesystem;

RunLock claim_output_dir(const std::string& dir) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw Error("output path '" + dir + "' is not a directory");
  fs::create_directories(dir, ec);
  if (ec) throw Error("cannot create output directory '" + dir + "': " + ec.message());
  // Locked before the emptiness check: of two runs started on one directory at once, one gets
  // the lock and the other an error, instead of both finding it empty. Nothing is written
  // into a directory that is refused: the pid goes into .lock only once it is ours.
  RunLock lock(dir, "run directory", false);
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const bool lock_file = entry.path().filename() == RunLock::kFileName;
    if (!lock_file)
      throw Error("output directory '" + dir +
                  "' already exists and is not empty (refusing to "
                  "overwrite; choose another --out)");
    if (!RunLock::is_cdacn_lock_file(entry.path()))
      throw Error("output directory '" + dir + "' holds a " + RunLock::kFileName +
                  " that is not cdacn's (refusing to overwrite it; choose another --out)");
  }
  if (ec) throw Error("cannot read output directory '" + dir + "': " + ec.message());
  lock.record_pid();
  return lock;
}

namespace {

std::string read_file(const fs::path& path) {
  std::ifstream is(path, std::ios::binary);
  std::ostringstream text;
  text << is.rdbuf();
  return text.str();
}

// A resumed run's checkpoint, found and its progress.json parsed once, by resume().
struct FoundCheckpoint {
  fs::path dir;
  Progress progress;
};

// One run of Algorithm 2 (thesis section VII) with the evaluation protocol around it. The loop
// itself is algorithm2(); everything it carries from one iteration to the next is in s_ and
// the members, so a checkpoint holds it and a resumed run continues exactly where it stopped.
class Run {
 public:
  // `learner`: the backend a resumed run trained with (its checkpoint's), instead of what
  // run.learner = auto would pick on this CPU.
  Run(const TrainConfig& cfg, const std::string& out, const TrainHooks& hooks,
      std::optional<teach::Demonstrations> demos,
      std::optional<agent::Implementation> learner = std::nullopt)
      : cfg_(cfg),
        out_(out),
        hooks_(hooks),
        env_(env::make_env(cfg.run.env, cfg.env_settings)),
        eval_env_(env::make_env(cfg.run.env, cfg.env_settings)),
        obs_(*env_, cfg.pixels(), static_cast<int>(cfg.net.frames)),
        eval_obs_(*eval_env_, cfg.pixels(), static_cast<int>(cfg.net.frames)),
        action_dim_(env_->spec().action_dim),
        rng_(static_cast<std::uint64_t>(cfg.run.seed) ^ 0xa5a5a5a5ULL),
        explorer_(cfg.exploration, static_cast<std::size_t>(action_dim_)),
        demos_(std::move(demos)) {
    env_->rng().reseed(static_cast<std::uint64_t>(cfg.run.seed));
    begin_episode();
    if (demos_) demo_fingerprint_ = file_fingerprint(cfg.run.demonstrations);
    agent::LearnerConfig lc = cfg.learner_config();
    if (learner) lc.implementation = *learner;
    try {
      learner_ = std::make_unique<agent::Learner>(cfg.net_config(obs_.obs_dim(), action_dim_), lc);
    } catch (const Error& e) {
      if (!learner) throw;
      throw Error("this run trained with the " + agent::to_string(*learner) +
                  " learner (run.learner = auto chose it where it started) and resumes with it, "
                  "but it cannot run here: " +
                  e.what());
    }
    // Which update backend trains this run, among the small files a result keeps (the
    // checkpoint, which also records it, is removed when the run finishes).
    write_file_atomically(fs::path(out_) / "learner.txt",
                          agent::to_string(learner_->implementation()) + "\n");
  }

  // `from`: the checkpoint to continue from; none for a new run (or a resume before the first).
  TrainOutcome run(const std::optional<FoundCheckpoint>& from) {
    const TrainOutcome outcome =
        cfg_.pixels() ? algorithm2<std::uint8_t>(from) : algorithm2<float>(from);
    if (!outcome.finished) return outcome;
    // The checksum first: a model.pt present always has its sidecar (core/hash.hpp).
    std::ostringstream model;
    torch::save(learner_->online(), model);
    const fs::path model_file = fs::path(out_) / "model.pt";
    write_file_atomically(checksum_sidecar(model_file),
                          sidecar_line(sha256_hex(model.view()), model_file));
    write_file_atomically(model_file, model.view());
    remove_checkpoints(out_);
    return outcome;
  }

 private:
  // Algorithm 2, one iteration per environment step, with the thesis's step numbers.
  template <class T>
  TrainOutcome algorithm2(const std::optional<FoundCheckpoint>& checkpoint) {
    Experience<T> memory(cfg_, obs_, action_dim_, demos_ ? &*demos_ : nullptr);
    if (checkpoint)
      restore(memory, *checkpoint);
    else
      memory.start(latest_frame<T>(obs_));
    log_.emplace(out_, checkpoint.has_value());
    // After the logs are cut back to the checkpoint: the event file is repaired against them.
    events_.emplace(out_, checkpoint.has_value());
    start_ = std::chrono::steady_clock::now();
    // The untrained policy is the curve's first point.
    if (!checkpoint && !evaluate_now(0)) return {false, 0, false};
    if (s_.evaluation_pending) {  // stopped during this iteration's evaluation: run it first
      if (!evaluate_now(s_.iteration)) return stop_in_evaluation(memory, s_.iteration);
      s_.evaluation_pending = false;
    }

    std::vector<double> action(static_cast<std::size_t>(action_dim_)), greedy;
    for (; s_.iteration < cfg_.run.iterations; ++s_.iteration) {
      const std::int64_t t = s_.iteration;
      // Step 1, act: with probability epsilon a uniform random action, else pi(s). (The
      // baselines act pi(s) plus noise instead.)
      const double epsilon = cfg_.exploration.epsilon(t);
      if (explorer_.needs_policy(t, epsilon, rng_))
        greedy = to_doubles(learner_->act(obs_.tensor()));
      explorer_.act(greedy, rng_, action);

      // Step 2, execute and store: the transition (s, a, r, s') goes into replay memory.
      const env::StepResult r = obs_.step(action);
      if (hooks_.on_step) hooks_.on_step(t, action, r);
      s_.episode_actions.push_back(action);
      memory.store(action, r, latest_frame<T>(obs_));
      s_.episode_return += r.reward;
      ++s_.episode_length;
      if (r.done()) {
        end_episode(t + 1);
        memory.begin_episode(latest_frame<T>(obs_));
      }

      std::optional<agent::TrainBatch> batch;
      if (memory.ready()) {  // once replay holds the warm-up
        // Step 3, sample a minibatch of b transitions.
        batch = memory.sample(rng_);
        // Steps 4-6, deltaC = y - Q(s, a) with y = r + gamma Q-(s', pi-(s')) from the target
        // networks (eq. 1), and deltaA from the actor rule (eq. 2-5); steps 6-7, the actor's
        // Adam steps kappa along deltaA, the critic's Adam steps theta on 1/2 deltaC^2 (a
        // shared torso gets both steps; docs/design.md). Learner::update runs its backend
        // (LibTorchLearner, or FusedLearner for state networks; agent/update_backend.hpp).
        s_.since_last_row.add(learner_->update(*batch));
      }
      // Step 8, every C iterations the target networks become copies of the online ones.
      const std::int64_t C = cfg_.learner.target_period;
      if (C > 0 && (t + 1) % C == 0) learner_->sync_target();
      if (hooks_.on_iteration) hooks_.on_iteration(t + 1, *learner_, batch ? &*batch : nullptr);

      if (const auto stopped = after_iteration(t + 1, epsilon, memory)) return *stopped;
    }
    return {true, s_.iteration, false};
  }

  // Starts a training episode, remembering the env's RNG state before the reset and, in the
  // loop, every action of the episode: replaying them rebuilds the env (and frame stack).
  void begin_episode() {
    s_.episode_rng = env_->rng().state();
    s_.episode_actions.clear();
    obs_.reset();
    explorer_.episode_start();
  }

  void end_episode(std::int64_t iterations_done) {
    log_->episode(s_.episodes, iterations_done, s_.episode_return, s_.episode_length);
    ++s_.episodes;
    s_.since_last_row.add_episode(s_.episode_return);
    s_.episode_return = 0;
    s_.episode_length = 0;
    begin_episode();
  }

  // The protocol around the algorithm after `done` iterations: evaluation, progress, periodic
  // checkpoints and stop requests. A value: stop the loop with it.
  template <class T>
  std::optional<TrainOutcome> after_iteration(std::int64_t done, double epsilon,
                                              Experience<T>& memory) {
    if (done % cfg_.run.eval_every == 0 && !evaluate_now(done))
      return stop_in_evaluation(memory, done);
    if (hooks_.on_progress && done % 250 == 0)
      hooks_.on_progress(done, seconds(), epsilon, last_ ? &*last_ : nullptr);
    const bool stop = hooks_.stop_requested && hooks_.stop_requested(done);
    if (done == cfg_.run.iterations) return std::nullopt;  // finishing: no checkpoint needed
    const bool periodic = cfg_.run.checkpoint_every > 0 && done % cfg_.run.checkpoint_every == 0;
    if (stop || periodic) save_checkpoint(memory, done);
    if (stop) return TrainOutcome{false, done, false};
    return std::nullopt;
  }

  // A checkpoint at `done` that owes the evaluation a stop cut short (TrainHooks).
  template <class T>
  TrainOutcome stop_in_evaluation(Experience<T>& memory, std::int64_t done) {
    s_.evaluation_pending = true;
    save_checkpoint(memory, done);
    return {false, done, false};
  }

  // The evaluation at `iteration` and its metrics row; false (nothing logged or counted) when
  // a stop request cut it short.
  bool evaluate_now(std::int64_t iteration) {
    MetricsRow row;
    row.iteration = iteration;
    const auto eval =
        evaluate(*learner_, eval_obs_, cfg_.run.eval_steps,
                 evaluation_seed(cfg_.run.seed, s_.evaluations), hooks_.interrupt_requested);
    if (!eval) return false;
    row.eval = *eval;
    if (iteration > 0) ++s_.evaluations;
    row.epsilon = cfg_.exploration.epsilon(iteration);
    row.episodes = s_.episodes;
    s_.since_last_row.fill(row);
    row.updates = learner_->updates();
    row.wall_seconds = seconds();
    log_->evaluation(row);
    events_->add(row);  // after the CSV row, the record it is rebuilt from (tensorboard.hpp)
    s_.since_last_row = RowAccumulator{};
    last_ = row;
    if (hooks_.on_eval) hooks_.on_eval(row);
    return true;
  }

  double seconds() const {
    return wall_offset_ +
           std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

  // Everything needed to continue at iteration `next` (docs/training.md, "Checkpoints").
  template <class T>
  void save_checkpoint(Experience<T>& memory, std::int64_t next) {
    Progress p;
    p.config = cfg_.to_toml();
    p.loop = s_;
    p.loop.iteration = next;
    p.agent_rng = rng_.state();
    p.noise_rng = learner_->noise_rng().state();
    p.ou_state = explorer_.ou().state();
    p.learner_updates = learner_->updates();
    p.wall_seconds = seconds();
    p.demonstrations_fingerprint = demo_fingerprint_;
    p.learner = agent::to_string(learner_->implementation());
    try {
      p.log_sizes = log_->sizes();
      p.log_sha256 = RunLog::prefix_sha256(out_, p.log_sizes);
      write_checkpoint(out_, [&](const fs::path& dir) {
        save_learner_state(*learner_, dir / "state.pt");
        write_file_atomically(dir / "replay.bin",
                              [&](std::ostream& os) { memory.replay().save(os); });
        write_file_atomically(dir / "progress.json", progress_to_json(p) + "\n");
      });
    } catch (const Error& e) {
      throw Error("no checkpoint at iteration " + std::to_string(next) + " (" + e.what() +
                  "); the previous checkpoint, if any, is kept");
    }
  }

  // Restores everything save_checkpoint() wrote; Error (and nothing changed on disk) if the
  // checkpoint does not belong to this run's configuration or cannot be read.
  template <class T>
  void restore(Experience<T>& memory, const FoundCheckpoint& checkpoint) {
    const fs::path& dir = checkpoint.dir;
    const fs::path progress_file = dir / "progress.json";
    const Progress& p = checkpoint.progress;
    check_progress(
        p, {cfg_.run.iterations, cfg_.run.eval_every, action_dim_, env_->spec().max_episode_steps},
        progress_file.string());
    // Compared as resolved configs, not as text: a checkpoint written before a key existed
    // holds that key's default (or its legacy value) and still belongs to this run.
    bool same = false;
    try {
      same =
          load_recorded_config_text(p.config, progress_file.string()).to_toml() == cfg_.to_toml();
    } catch (const Error&) {
    }
    if (!same)
      throw Error("checkpoint in " + dir.string() +
                  " was written for another configuration "
                  "(environment, network or settings differ from " +
                  out_ + "/config.toml)");
    try {
      RunLog::check_rows(out_, p.log_sizes, p.loop.evaluations, p.loop.episodes, p.log_sha256);
    } catch (const Error& e) {
      throw Error("cannot resume from " + dir.string() + ": " + e.what());
    }
    load_learner_state(*learner_, dir / "state.pt");
    std::ifstream replay_file(dir / "replay.bin", std::ios::binary);
    memory.replay().load(replay_file);
    try {
      if (p.demonstrations_fingerprint != demo_fingerprint_)
        throw Error("the demonstrations file " + cfg_.run.demonstrations +
                    " changed since the checkpoint was written");
      s_ = p.loop;
      rng_.set_state(p.agent_rng);
      learner_->set_updates(p.learner_updates);
      learner_->noise_rng().set_state(p.noise_rng);
      wall_offset_ = p.wall_seconds;
      // The current training episode: the same RNG state before its reset, the same actions.
      env_->rng().set_state(p.loop.episode_rng);
      begin_episode();
      for (const auto& action : p.loop.episode_actions) {
        const auto r = obs_.step(action);
        s_.episode_actions.push_back(action);
        if (r.done()) throw Error("the recorded episode ended early");
      }
      explorer_.ou().set_state(p.ou_state);
      RunLog::cut_back(out_, p.log_sizes);
    } catch (const Error& e) {
      throw Error("cannot resume from " + dir.string() + ": " + e.what());
    }
  }

  const TrainConfig& cfg_;
  std::string out_;
  const TrainHooks& hooks_;
  std::unique_ptr<env::Env> env_, eval_env_;
  Observer obs_, eval_obs_;
  std::int64_t action_dim_;
  Rng rng_;  // exploration coins and replay sampling
  agent::Explorer explorer_;
  std::unique_ptr<agent::Learner> learner_;
  std::optional<teach::Demonstrations> demos_;
  std::uint64_t demo_fingerprint_ = 0;
  std::optional<RunLog> log_;
  std::optional<EventLog> events_;  // TensorBoard's view of metrics.csv

  LoopState s_;
  double wall_offset_ = 0;  // seconds run before the last resume
  std::chrono::steady_clock::time_point start_;
  std::optional<MetricsRow> last_;
};

}  // namespace

void configure_compute(const TrainConfig& config) {
  keep_freed_memory();
  torch::set_num_threads(config.threads_used());
}

namespace {
// The run's teacher file, read and checked against the environment (Error otherwise).
std::optional<teach::Demonstrations> demonstrations_of(const TrainConfig& config) {
  if (config.run.demonstrations.empty()) return std::nullopt;
  teach::Demonstrations d = teach::read_demonstrations(config.run.demonstrations);
  teach::check_compatible(d, env::env_spec(config.run.env, config.env_settings));
  return d;
}
}  // namespace

TrainOutcome train(const TrainConfig& config, const std::string& out_dir, const TrainHooks& hooks) {
  // Everything that can be checked is checked before the output directory is made.
  config.validate();
  auto demos = demonstrations_of(config);
  const RunLock lock = claim_output_dir(out_dir);
  if (hooks.on_start) hooks.on_start(0);
  configure_compute(config);
  torch::manual_seed(static_cast<std::uint64_t>(config.run.seed));
  write_file_atomically(fs::path(out_dir) / "config.toml", config.to_toml());
  Run run(config, out_dir, hooks, std::move(demos));
  return run.run(std::nullopt);
}

namespace {
// RUN's checkpoint with its progress.json parsed (Error if it cannot be), or none.
std::optional<FoundCheckpoint> read_checkpoint(const fs::path& run_dir) {
  const auto dir = find_checkpoint(run_dir);
  if (!dir) return std::nullopt;
  const fs::path file = *dir / "progress.json";
  return FoundCheckpoint{*dir, progress_from_json(read_file(file), file.string())};
}

// The backend a run.learner = auto run trained with, from its checkpoint (nullopt for an
// explicit run.learner, or a checkpoint from before it was recorded: auto as before).
std::optional<agent::Implementation> recorded_learner(const Progress& p,
                                                      const TrainConfig& config) {
  if (config.learner_config().implementation != agent::Implementation::Auto) return std::nullopt;
  if (p.learner.empty()) return std::nullopt;
  return agent::implementation_names().parse(p.learner);
}
}  // namespace

TrainOutcome resume(const std::string& run_dir, const TrainHooks& hooks) {
  const fs::path cfg_path = fs::path(run_dir) / "config.toml";
  if (!fs::is_directory(run_dir)) throw Error("run directory '" + run_dir + "' does not exist");
  if (!fs::exists(cfg_path))
    throw Error("'" + run_dir + "' is not a run directory (no config.toml)");
  const RunLock lock(run_dir);
  const TrainConfig config = load_recorded_config(cfg_path.string());
  config.validate();
  if (fs::exists(fs::path(run_dir) / "model.pt")) return {true, config.run.iterations, true};
  // A corrupt checkpoint is an error before anything is touched.
  const auto checkpoint = read_checkpoint(run_dir);
  const auto learner = checkpoint ? recorded_learner(checkpoint->progress, config) : std::nullopt;
  auto demos = demonstrations_of(config);
  if (hooks.on_start) hooks.on_start(checkpoint ? checkpoint->progress.loop.iteration : 0);
  configure_compute(config);
  torch::manual_seed(static_cast<std::uint64_t>(config.run.seed));
  Run run(config, run_dir, hooks, std::move(demos), learner);
  return run.run(checkpoint);
}

}  // namespace cdacn::train
