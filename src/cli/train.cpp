// `cdacn train` and `cdacn eval`: the training loop of Algorithm 2 with the thesis's
// evaluation protocol, and greedy evaluation of a saved run (docs/training.md).
#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <functional>
#include <iostream>
#include <optional>
#include <thread>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/atomic_file.hpp"
#include "core/crash_report.hpp"
#include "core/error.hpp"
#include "env/registry.hpp"
#include "nn/openmp_signals.hpp"
#include "train/config_file.hpp"
#include "train/evaluation.hpp"
#include "train/observer.hpp"
#include "train/presets.hpp"
#include "train/train_config.hpp"
#include "train/trainer.hpp"

namespace cdacn::cli {

namespace {

struct TrainOptions {
  std::string preset = "quick";
  std::string config;
  std::vector<std::string> set;
  std::string out;
  std::string resume;
  std::string demonstrations;
  bool print_config = false;
  bool print_keys = false;
};

// SIGINT / SIGTERM ask the loop to write a checkpoint and stop (docs/training.md). They are
// blocked while the run goes and taken only where the loop asks (take_stop_signal): one
// delivered in the middle of a oneDNN matmul corrupted the heap (about 1 in 18 SIGTERMs at a
// random moment; docs/training.md, "When a run crashes"). The handler stays for any thread that
// was started before the block and so could still be handed the signal.
volatile std::sig_atomic_t g_stop_signal = 0;
extern "C" void on_stop_signal(int signo) { g_stop_signal = signo; }

// True once SIGINT or SIGTERM has come; takes a pending one without waiting.
bool take_stop_signal() {
  if (g_stop_signal == 0) {
    const sigset_t set = nn::stop_signals();
    const timespec now{0, 0};
    const int signo = sigtimedwait(&set, nullptr, &now);
    if (signo > 0) g_stop_signal = signo;
  }
  return g_stop_signal != 0;
}

std::string timestamp() {
  const std::time_t now = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%d-%H%M%S", std::localtime(&now));
  return buf;
}

train::TrainConfig resolve(const TrainOptions& o) {
  Overrides overrides;
  for (const auto& s : o.set) overrides.push_back(parse_override(s));
  if (!o.demonstrations.empty()) overrides.emplace_back("run.demonstrations", o.demonstrations);
  return train::resolve_config(o.preset, o.config, overrides);
}

// A testing aid that makes a signal's moment deterministic (docs/training.md):
// CDACN_PAUSE_AT=N:FILE makes the run, once iteration N is done, create FILE (an empty regular
// file; a grid's runs share one) and wait there, up to two minutes, for SIGINT or SIGTERM.
struct PausePoint {
  std::int64_t iteration;
  std::string marker;
};
std::optional<PausePoint> pause_point() {
  const char* v = std::getenv("CDACN_PAUSE_AT");
  if (!v || !*v) return std::nullopt;
  const std::string text(v);
  const auto colon = text.find(':');
  char* end = nullptr;
  const long long n = std::strtoll(text.c_str(), &end, 10);
  if (colon == std::string::npos || end != text.c_str() + colon || n < 1 ||
      colon + 1 == text.size())
    throw Error("CDACN_PAUSE_AT must be ITERATION:FILE (got '" + text + "')");
  return PausePoint{n, text.substr(colon + 1)};
}

void wait_for_signal(const std::string& marker) {
  const int fd = ::open(marker.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
  if (fd >= 0)
    ::close(fd);
  else if (errno != EEXIST || !std::filesystem::is_regular_file(marker))
    throw Error("CDACN_PAUSE_AT: cannot create " + marker + " as a new regular file");
  const auto until = std::chrono::steady_clock::now() + std::chrono::minutes(2);
  while (!take_stop_signal() && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
}

train::TrainHooks console_hooks(const train::TrainConfig& cfg) {
  const bool tty = isatty(STDERR_FILENO);
  train::TrainHooks hooks;
  hooks.on_eval = [tty](const train::MetricsRow& r) {
    if (tty) std::cerr << "\r\033[K";
    char line[256];
    std::snprintf(line, sizeof line,
                  "eval @ %lld: avg reward/step %.5f  avg Q %.4f  |a| %.3f (%.0f%% at bound)  "
                  "eps %.3f  train return %.3f  %.0fs\n",
                  static_cast<long long>(r.iteration), r.eval.avg_reward, r.eval.avg_q,
                  r.eval.mean_abs_action, 100 * r.eval.saturated_fraction, r.epsilon,
                  r.train_return, r.wall_seconds);
    std::cerr << line;
  };
  if (tty)
    hooks.on_progress = [total = cfg.run.iterations](std::int64_t t, double secs, double eps,
                                                     const train::MetricsRow*) {
      char line[160];
      std::snprintf(line, sizeof line, "\r\033[Kiteration %lld/%lld  %.0f it/s  eps %.3f",
                    static_cast<long long>(t), static_cast<long long>(total),
                    secs > 0 ? static_cast<double>(t) / secs : 0.0, eps);
      std::cerr << line << std::flush;
    };
  g_stop_signal = 0;
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
  const sigset_t stops = nn::stop_signals();
  // Blocked from here on (take_stop_signal); the threads started from here inherit it.
  pthread_sigmask(SIG_BLOCK, &stops, nullptr);
  install_crash_report("cdacn train");  // a crash names itself and its iteration in the log
  hooks.stop_requested = [pause = pause_point()](std::int64_t done) {
    crash_report_progress(done);
    if (pause && done == pause->iteration) wait_for_signal(pause->marker);
    return take_stop_signal();
  };
  hooks.interrupt_requested = [] { return take_stop_signal(); };  // within an evaluation too
  return hooks;
}

// Exit status: 0 finished, 128 + signal number when a signal stopped it (checkpoint written).
int report(const train::TrainOutcome& outcome, const std::string& out) {
  if (isatty(STDERR_FILENO)) std::cerr << "\r\033[K";
  if (outcome.finished) {
    std::cerr << "cdacn train: done; metrics in " << out << "/metrics.csv\n";
    return kExitOk;
  }
  if (outcome.iterations == 0)
    std::cerr << "cdacn train: stopped during the untrained policy's evaluation (nothing to "
                 "keep); start it again with: cdacn train --resume "
              << out << "\n";
  else
    std::cerr << "cdacn train: stopped at iteration " << outcome.iterations
              << "; checkpoint written, continue with: cdacn train --resume " << out << "\n";
  return 128 + static_cast<int>(g_stop_signal);
}

// The run's first line in its log: what it trains and where, and for a resume where it picks
// up (a grid's or a Slurm job's log then shows where each of its jobs began).
void say_start(const train::TrainConfig& cfg, const std::string& out, std::int64_t from,
               bool resumed) {
  std::cerr << "cdacn train: " << (resumed ? "resuming " : "") << cfg.variant().to_string()
            << " on " << cfg.run.env << " (" << train::to_string(cfg.run.observation) << "), ";
  if (!resumed)
    std::cerr << cfg.run.iterations << " iterations";
  else if (from == 0)
    std::cerr << "no checkpoint: from the start, " << cfg.run.iterations << " iterations";
  else
    std::cerr << "from its checkpoint at iteration " << from << " of " << cfg.run.iterations;
  std::cerr << ", output " << out << "\n";
}

int run_train(const TrainOptions& o) {
  if (o.print_keys) {
    std::cout << train::key_table_markdown();
    return kExitOk;
  }
  if (!o.resume.empty()) {
    train::TrainConfig cfg;
    const std::string cfg_path = o.resume + "/config.toml";
    if (std::filesystem::exists(cfg_path)) cfg = train::load_recorded_config(cfg_path);
    train::TrainHooks hooks = console_hooks(cfg);
    hooks.on_start = [&](std::int64_t from) { say_start(cfg, o.resume, from, true); };
    const auto outcome = train::resume(o.resume, hooks);
    if (outcome.already_finished) {
      std::cerr << "cdacn train: " << o.resume << " already finished (model.pt exists)\n";
      return kExitOk;
    }
    return report(outcome, o.resume);
  }
  const train::TrainConfig cfg = resolve(o);
  if (o.print_config) {
    std::cout << cfg.to_toml();
    return kExitOk;
  }
  const std::string out = !o.out.empty()
                              ? o.out
                              : "runs/" + o.preset + "-" + cfg.variant().to_string() + "-seed" +
                                    std::to_string(cfg.run.seed) + "-" + timestamp();
  train::TrainHooks hooks = console_hooks(cfg);
  // After the output directory is claimed: an error comes before anything is printed.
  hooks.on_start = [&](std::int64_t from) { say_start(cfg, out, from, false); };
  return report(train::train(cfg, out, hooks), out);
}

struct EvalOptions {
  std::string run;
  std::string steps = "2000";
  std::string seed = "0";
  std::string trace;  // CSV of every greedy step; "" for none
  bool force = false;
};

// `cdacn eval --trace`: one row per greedy step, so a reader can see what the policy does
// (which sign a saturated actor's torque has where, when an episode ends), not only its means.
// Streamed to the file's temporary (core/atomic_file.hpp): a trace of a billion steps never
// sits in memory, and the file appears under its name only once complete.
class TraceCsv {
 public:
  TraceCsv(const std::string& path, std::size_t action_dim) : file_(path) {
    std::ostream& out = file_.stream();
    out << "step,episode,q,reward,done";
    for (std::size_t k = 0; k < action_dim; ++k) out << ",a" << k;
    out << "\n";
  }
  void add(const train::EvalStep& s) {
    std::ostream& out = file_.stream();
    out << s.step << ',' << s.episode << ',' << format_real(s.q) << ',' << format_real(s.reward)
        << ',' << (s.done ? '1' : '0');
    for (double a : s.action) out << ',' << format_real(a);
    out << '\n';
  }
  void commit() { file_.commit(); }

 private:
  AtomicFile file_;
};

void run_eval(const EvalOptions& o) {
  const std::int64_t steps = parse_integer(o.steps, "--steps", 1, 1'000'000'000);
  const std::uint64_t seed = parse_seed(o.seed, "--seed");
  if (!o.trace.empty()) check_output_file(o.trace, o.force);  // before the slow part
  auto loaded = train::load_run(o.run);
  auto env = env::make_env(loaded.config.run.env, loaded.config.env_settings);
  train::Observer observer(*env, loaded.config.pixels(),
                           static_cast<int>(loaded.config.net.frames));
  std::optional<TraceCsv> trace;
  std::function<void(const train::EvalStep&)> on_step;
  if (!o.trace.empty()) {
    prepare_output_file(o.trace, o.force);
    trace.emplace(o.trace, static_cast<std::size_t>(env->spec().action_dim));
    on_step = [&trace](const train::EvalStep& s) { trace->add(s); };
  }
  const auto e = *train::evaluate(*loaded.learner, observer, steps, seed, {}, on_step);
  if (trace) trace->commit();
  nlohmann::json j = {{"run", o.run},
                      {"variant", loaded.config.variant().to_string()},
                      {"env", loaded.config.run.env},
                      {"steps", steps},
                      {"avg_reward", e.avg_reward},
                      {"avg_q", e.avg_q},
                      {"episodes", e.episodes},
                      // the mean return of the episodes that ended; null if none did
                      {"eval_return", std::isfinite(e.avg_return) ? nlohmann::json(e.avg_return)
                                                                  : nlohmann::json()},
                      {"mean_abs_action", e.mean_abs_action},
                      {"saturated_fraction", e.saturated_fraction}};
  std::cout << j.dump() << '\n';
}

}  // namespace

void add_train_command(CLI::App& app, int& status) {
  auto opts = std::make_shared<TrainOptions>();
  auto* cmd = app.add_subcommand("train", "train an agent (Algorithm 2 + evaluation protocol)");
  cmd->add_option("--preset", opts->preset,
                  "named starting configuration: quick (default), pendulum-state, acrobot-state, "
                  "acrobot-pixels, bounce-state, bounce-pixels, ddpg, td3");
  cmd->add_option("--config", opts->config, "TOML file with [run], [agent], [env] tables");
  cmd->add_option("--set", opts->set, "override: section.key=value (repeatable)")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
  cmd->add_option("--out", opts->out,
                  "output directory (must not exist or be empty; default runs/<preset>-...)");
  cmd->add_flag("--print-config", opts->print_config, "print the resolved config and exit");
  cmd->add_flag("--print-keys", opts->print_keys,
                "print every [run] and [agent] key (default, values, meaning) as a Markdown table");
  cmd->add_option("--demonstrations", opts->demonstrations,
                  "teacher file (cdacn record / play) prefilling replay memory; mix it into "
                  "every minibatch with --set agent.demo_fraction=F");
  auto* resume = cmd->add_option("--resume", opts->resume,
                                 "continue the run in this directory from its checkpoint");
  for (const char* other :
       {"--preset", "--config", "--set", "--out", "--print-config", "--demonstrations"})
    resume->excludes(other);
  cmd->callback([opts, &status] { status = run_train(*opts); });
}

void add_eval_command(CLI::App& app, int& status) {
  auto opts = std::make_shared<EvalOptions>();
  auto* cmd = app.add_subcommand("eval", "run a trained model greedily and print its figures");
  cmd->add_option("--run", opts->run, "run directory written by 'cdacn train'")->required();
  cmd->add_option("--steps", opts->steps, "greedy steps (default 2000)");
  cmd->add_option("--seed", opts->seed, "evaluation environment seed (default 0)");
  cmd->add_option("--trace", opts->trace,
                  "write every greedy step to this CSV: step, episode, q, reward, done, the "
                  "action's components")
      ->type_name("FILE.csv");
  cmd->add_flag("--force", opts->force, "overwrite an existing --trace file");
  cmd->callback([opts, &status] {
    run_eval(*opts);
    status = kExitOk;
  });
}

}  // namespace cdacn::cli
