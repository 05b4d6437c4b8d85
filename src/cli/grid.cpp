// `cdacn grid`: runs a grid of training runs (train/grid.hpp) as child processes of this
// binary, several at once within a CPU budget, skipping finished runs and resuming interrupted
// ones, so a grid can be stopped (Ctrl-C, SIGTERM, a reboot) and started again with the same
// command. Each run's output goes to GRID/<group>/<variant>/seed<k>.log.
#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <map>
#include <sstream>
#include <thread>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "cli/grid_backends.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_io.hpp"
#include "core/run_lock.hpp"
#include "train/grid.hpp"

namespace cdacn::cli {

namespace {

namespace fs = std::filesystem;

struct GridOptions {
  std::string out;
  std::string envs = "acrobot,bounce";
  std::string observation = "pixels";
  std::string rules = "S,TD,G,H";
  std::string arch = "consolidated,separate";
  std::string baselines;
  std::string seeds = "1";
  std::string seed_list;
  std::vector<std::string> set;
  std::string cpus;
  bool dry_run = false;
  std::string backend = "local";
  train::SlurmOptions slurm;
  std::string status_dir, cancel_dir;  // `grid status GRID`, `grid cancel GRID`
};

std::vector<std::string> split_list(const std::string& text, const std::string& flag) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    if (item.empty()) throw Error(flag + ": empty entry in '" + text + "'");
    out.push_back(item);
  }
  if (out.empty()) throw Error(flag + ": empty list");
  return out;
}

train::GridSpec make_spec(const GridOptions& o) {
  train::GridSpec s;
  s.envs = split_list(o.envs, "--envs");
  s.observation = o.observation;
  // "none": only the baselines (e.g. to add them beside an existing thesis grid).
  s.rules = o.rules == "none" ? std::vector<std::string>{} : split_list(o.rules, "--rules");
  s.consolidated.clear();
  for (const auto& a : split_list(o.arch, "--arch")) {
    if (a != "consolidated" && a != "separate")
      throw Error("--arch: unknown architecture '" + a + "' (known: consolidated, separate)");
    s.consolidated.push_back(a == "consolidated");
  }
  if (!o.baselines.empty()) s.baselines = split_list(o.baselines, "--baselines");
  s.seeds.clear();
  if (!o.seed_list.empty()) {
    for (const auto& t : split_list(o.seed_list, "--seed-list"))
      s.seeds.push_back(parse_integer(t, "--seed-list", 0, 1'000'000'000));
  } else {
    const std::int64_t k = parse_integer(o.seeds, "--seeds", 1, 1000);
    for (std::int64_t i = 0; i < k; ++i) s.seeds.push_back(i);
  }
  for (const auto& entry : o.set) s.overrides.push_back(parse_override(entry));
  return s;
}

volatile std::sig_atomic_t g_grid_stop = 0;
extern "C" void on_grid_signal(int signo) { g_grid_stop = signo; }

std::string self_path() {
  std::error_code ec;
  const auto p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw Error("cannot find this program's path (/proc/self/exe)");
  return p.string();
}

// Error when another process (a grid started twice, a killed grid's last child) holds the
// lock of one of the runs: the grid must never write a run beside it.
void require_unlocked(const train::GridRun& run) {
  if (const auto pid = RunLock::holder(run.dir))
    throw Error("grid: " + run.dir + " is in use by another cdacn process" +
                (*pid > 0 ? " (pid " + std::to_string(*pid) + ")" : std::string()) +
                "; stop it or wait for it, then run the grid again");
}

// Starts `cdacn train` for one run, output to its log file. The child gets SIGTERM when the
// grid dies, however it dies (PR_SET_PDEATHSIG): it writes its checkpoint and exits instead
// of running on beside the next grid.
pid_t launch(const std::string& exe, const train::GridRun& run) {
  const fs::path dir(run.dir);
  std::error_code ec;
  fs::create_directories(dir.parent_path(), ec);
  if (ec) throw Error("cannot create " + dir.parent_path().string() + ": " + ec.message());
  std::vector<std::string> args{exe, "train"};
  if (run.status == train::RunStatus::Interrupted) {
    args.insert(args.end(), {"--resume", run.dir});
  } else {
    const std::string spec = run.dir + ".toml";
    write_file_atomically(spec, run.config.to_toml());
    args.insert(args.end(), {"--config", spec, "--out", run.dir});
  }
  const std::string log = run.dir + ".log";
  const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) throw Error("cannot write '" + log + "': " + system_reason(errno));
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    close(fd);
    throw Error(std::string("cannot start a run: ") + std::strerror(errno));
  }
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(128 + SIGTERM);  // the grid died before prctl took effect
    dup2(fd, STDOUT_FILENO);  // dup2 clears O_CLOEXEC on the copies
    dup2(fd, STDERR_FILENO);
    close(fd);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(exe.c_str(), argv.data());
    _exit(127);
  }
  close(fd);
  return pid;
}

struct Running {
  const train::GridRun* run;
  int threads;
  std::chrono::steady_clock::time_point start;
};

int run_grid(const GridOptions& o) {
  if (o.out.empty()) throw Error("--out is required");
  if (o.backend != "local" && o.backend != "slurm")
    throw Error("--backend: unknown backend '" + o.backend + "' (known: local, slurm)");
  const bool slurm_options = !o.slurm.partition.empty() || !o.slurm.time.empty() ||
                             !o.slurm.account.empty() || !o.slurm.qos.empty() ||
                             !o.slurm.sbatch_args.empty();
  if (o.backend == "local" && slurm_options)
    throw Error("--partition, --time, --account, --qos and --sbatch-arg need --backend slurm");
  if (o.backend == "slurm" && !o.cpus.empty())
    throw Error("--cpus is the local backend's budget; under Slurm each run asks for its threads");
  if (fs::exists(o.out) && !fs::is_directory(o.out))
    throw Error("grid directory '" + o.out + "' exists and is not a directory");
  train::SlurmOptions slurm = o.slurm;
  if (!slurm.time.empty())
    slurm.signal_seconds = train::signal_lead_seconds(train::slurm_time_seconds(slurm.time));
  const auto runs = train::plan_grid(make_spec(o), o.out);
  if (o.backend == "slurm" && !o.dry_run) {
    require_sbatch();  // before anything is written
    const bool existed = fs::exists(o.out);
    std::error_code ec;
    fs::create_directories(o.out, ec);
    if (ec) throw Error("cannot create grid directory '" + o.out + "': " + ec.message());
    int status = kExitOk;
    try {
      const RunLock grid_lock(o.out, "grid directory");  // no local grid beside the submission
      status = submit_to_slurm(runs, o.out, slurm, self_path());
      record_grid_runs(o.out, runs);
    } catch (const Error&) {
      if (!existed) fs::remove_all(o.out, ec);  // a refused first submission leaves nothing
      throw;
    }
    return status;
  }
  const int cpus = o.cpus.empty() ? static_cast<int>(std::max(1u, std::thread::hardware_concurrency()))
                                  : static_cast<int>(parse_integer(o.cpus, "--cpus", 1, 4096));
  std::map<train::RunStatus, int> count;
  for (const auto& r : runs) ++count[r.status];
  std::cerr << "cdacn grid: " << runs.size() << " runs in " << o.out << " ("
            << count[train::RunStatus::Finished] << " finished, "
            << count[train::RunStatus::Interrupted] << " to resume, "
            << count[train::RunStatus::New] << " new), up to " << cpus << " CPUs\n";
  if (o.dry_run) {
    for (const auto& r : runs)
      std::cout << r.dir << '\t' << to_string(r.status) << '\t' << r.config.threads_used()
                << " thread(s)\n";
    return kExitOk;
  }

  // One grid per directory, for its whole life; and no run another process still holds.
  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec) throw Error("cannot create grid directory '" + o.out + "': " + ec.message());
  const RunLock grid_lock(o.out, "grid directory");
  for (const auto& r : runs)
    if (r.status != train::RunStatus::Finished) require_unlocked(r);
  record_grid_runs(o.out, runs);
  const std::string exe = self_path();
  g_grid_stop = 0;
  // Without SA_RESTART, so a signal interrupts waitpid() below and is passed on at once.
  struct sigaction action {};
  action.sa_handler = on_grid_signal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  std::map<pid_t, Running> running;
  std::vector<std::string> failed;
  std::size_t next = 0, done = count[train::RunStatus::Finished];
  int used = 0;
  bool forwarded = false;
  while (true) {
    // Launch while the budget allows (a run wider than the budget runs alone).
    while (!g_grid_stop && next < runs.size()) {
      const auto& r = runs[next];
      if (r.status == train::RunStatus::Finished) { ++next; continue; }
      const int threads = r.config.threads_used();
      if (!running.empty() && used + threads > cpus) break;
      running[launch(exe, r)] = {&r, threads, std::chrono::steady_clock::now()};
      used += threads;
      std::cerr << "cdacn grid: start " << r.dir << " (" << to_string(r.status) << ")\n";
      ++next;
    }
    if (running.empty()) break;
    if (g_grid_stop && !forwarded) {  // each run writes a checkpoint and exits
      for (const auto& [child, _] : running) kill(child, SIGTERM);
      forwarded = true;
    }
    int st = 0;
    const pid_t pid = waitpid(-1, &st, 0);
    if (pid < 0) {
      if (errno != EINTR) throw Error(std::string("waiting for runs: ") + std::strerror(errno));
      continue;
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const Running ran = it->second;
    running.erase(it);
    used -= ran.threads;
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - ran.start).count();
    if (WIFEXITED(st) && WEXITSTATUS(st) == 0) {
      ++done;
      std::cerr << "cdacn grid: [" << done << "/" << runs.size() << "] finished "
                << ran.run->dir << " in " << static_cast<long>(secs) << " s\n";
    } else if (g_grid_stop) {
      std::cerr << "cdacn grid: stopped " << ran.run->dir << " (checkpoint written)\n";
    } else {
      failed.push_back(ran.run->dir);
      std::cerr << "cdacn grid: FAILED " << ran.run->dir << " (see " << ran.run->dir
                << ".log)\n";
    }
  }
  if (g_grid_stop) {
    std::cerr << "cdacn grid: stopped; run the same command again to continue\n";
    return 128 + static_cast<int>(g_grid_stop);
  }
  if (!failed.empty()) {
    std::cerr << "cdacn grid: " << failed.size() << " run(s) failed\n";
    return kExitFailed;
  }
  std::cerr << "cdacn grid: all " << runs.size() << " runs finished\n";
  return kExitOk;
}

}  // namespace

void add_grid_command(CLI::App& app, int& status) {
  auto o = std::make_shared<GridOptions>();
  auto* cmd = app.add_subcommand(
      "grid", "run a grid of training runs (default: the thesis's 16 variants from pixels)");
  cmd->add_option("--out", o->out, "grid directory (runs go to OUT/<env>-<obs>/<variant>/seed<k>)");
  cmd->add_option("--envs", o->envs, "comma-separated environments (default acrobot,bounce)");
  cmd->add_option("--observation", o->observation, "pixels (default) or state");
  cmd->add_option("--rules", o->rules,
                  "comma-separated actor rules (default S,TD,G,H; none: only --baselines)");
  cmd->add_option("--arch", o->arch, "consolidated,separate (default both)");
  cmd->add_option("--baselines", o->baselines, "reference algorithms to add: ddpg,td3");
  cmd->add_option("--seeds", o->seeds, "number of seeds, 0..K-1 (default 1)");
  cmd->add_option("--seed-list", o->seed_list, "explicit comma-separated seeds")
      ->excludes("--seeds");
  cmd->add_option("--set", o->set, "override for every run: section.key=value (repeatable)")
      ->allow_extra_args(false);
  cmd->add_option("--cpus", o->cpus, "CPU budget: sum of the runs' threads (default: all cores)");
  cmd->add_flag("--dry-run", o->dry_run, "list the runs and their status, run nothing");
  cmd->add_option("--backend", o->backend,
                  "local (default: child processes here) or slurm (one job array, docs/cluster.md)");
  cmd->add_option("--partition", o->slurm.partition, "Slurm partition");
  cmd->add_option("--time", o->slurm.time,
                  "Slurm time limit per job (a longer run continues in the next job)");
  cmd->add_option("--account", o->slurm.account, "Slurm account");
  cmd->add_option("--qos", o->slurm.qos, "Slurm quality of service");
  cmd->add_option("--sbatch-arg", o->slurm.sbatch_args, "passed on to sbatch (repeatable)")
      ->allow_extra_args(false);
  auto* status_cmd = cmd->add_subcommand("status", "one line per run of GRID, then totals");
  status_cmd->add_option("grid", o->status_dir, "grid directory")->required();
  auto* cancel_cmd = cmd->add_subcommand(
      "cancel", "stop GRID's jobs (Slurm) or its local grid; checkpoints stay resumable");
  cancel_cmd->add_option("grid", o->cancel_dir, "grid directory")->required();
  cmd->require_subcommand(0, 1);
  status_cmd->callback([o, &status] { status = grid_status(o->status_dir); });
  cancel_cmd->callback([o, &status] { status = grid_cancel(o->cancel_dir); });
  cmd->callback([o, &status, cmd] {
    if (cmd->get_subcommands().empty()) status = run_grid(*o);
  });
}

}  // namespace cdacn::cli
