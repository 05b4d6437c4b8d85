#include "grid/local_backend.hpp"

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_io.hpp"
#include "core/run_lock.hpp"
#include "grid/status.hpp"

namespace cdacn::grid {

namespace {

namespace fs = std::filesystem;

volatile std::sig_atomic_t g_grid_stop = 0;
extern "C" void on_grid_signal(int signo) { g_grid_stop = signo; }

// How `cdacn train` ends when a SIGINT or SIGTERM stops it: exit 130 or 143 once its checkpoint
// is written, or killed by the signal itself if it came before train took the signals over.
// Any other death (SIGABRT, SIGSEGV, ...) is a crash, during a grid's stop as at any time.
bool is_a_stop(int st) {
  if (WIFEXITED(st)) return WEXITSTATUS(st) == 128 + SIGINT || WEXITSTATUS(st) == 128 + SIGTERM;
  return WIFSIGNALED(st) && (WTERMSIG(st) == SIGINT || WTERMSIG(st) == SIGTERM);
}

// Starts `cdacn train` for one run, output to its log file. The child gets SIGTERM when the
// grid dies, however it dies (PR_SET_PDEATHSIG): it writes its checkpoint and exits instead
// of running on beside the next grid.
pid_t launch(const std::string& exe, const GridRun& run) {
  const fs::path dir(run.dir);
  std::error_code ec;
  fs::create_directories(dir.parent_path(), ec);
  if (ec) throw Error("cannot create " + dir.parent_path().string() + ": " + ec.message());
  std::vector<std::string> args{exe, "train"};
  if (run.status == RunStatus::Interrupted) {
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
    dup2(fd, STDOUT_FILENO);                        // dup2 clears O_CLOEXEC on the copies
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

// The runs of one grid as child processes: started in order while the budget allows, each
// reported as it ends; a signal to the grid is passed on to them.
class Scheduler {
 public:
  Scheduler(const std::vector<GridRun>& runs, int cpus, std::ostream& log)
      : runs_(runs), cpus_(cpus), log_(log), exe_(this_program()) {
    for (const auto& r : runs)
      if (r.status == RunStatus::Finished) ++done_;
  }

  int run() {
    g_grid_stop = 0;
    // Without SA_RESTART, so a signal interrupts waitpid() below and is passed on at once.
    struct sigaction action {};
    action.sa_handler = on_grid_signal;
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, nullptr);
    sigaction(SIGTERM, &action, nullptr);
    while (true) {
      start_while_the_budget_allows();
      if (running_.empty()) break;
      if (g_grid_stop && !forwarded_) {  // each run writes a checkpoint and exits
        for (const auto& [child, _] : running_) kill(child, SIGTERM);
        forwarded_ = true;
      }
      wait_for_one();
    }
    return outcome();
  }

 private:
  struct Running {
    const GridRun* run;
    int threads;
    std::chrono::steady_clock::time_point start;
  };

  // A run wider than the budget runs alone.
  void start_while_the_budget_allows() {
    while (!g_grid_stop && next_ < runs_.size()) {
      const auto& r = runs_[next_];
      if (r.status == RunStatus::Finished) {
        ++next_;
        continue;
      }
      const int threads = r.config.threads_used();
      if (!running_.empty() && used_ + threads > cpus_) break;
      running_[launch(exe_, r)] = {&r, threads, std::chrono::steady_clock::now()};
      used_ += threads;
      log_ << "cdacn grid: start " << r.dir << " (" << to_string(r.status) << ")\n";
      ++next_;
    }
  }

  void wait_for_one() {
    int st = 0;
    const pid_t pid = waitpid(-1, &st, 0);
    if (pid < 0) {
      if (errno != EINTR) throw Error(std::string("waiting for runs: ") + std::strerror(errno));
      return;
    }
    const auto it = running_.find(pid);
    if (it == running_.end()) return;
    const Running ran = it->second;
    running_.erase(it);
    used_ -= ran.threads;
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - ran.start).count();
    if (WIFEXITED(st) && WEXITSTATUS(st) == 0) {
      ++done_;
      log_ << "cdacn grid: [" << done_ << "/" << runs_.size() << "] finished " << ran.run->dir
           << " in " << static_cast<long>(secs) << " s\n";
    } else if (is_a_stop(st)) {  // the grid's stop passed on, or one sent to the run itself
      stopped_.push_back(ran.run->dir);
      log_ << "cdacn grid: stopped " << ran.run->dir
           << (WIFEXITED(st) ? " (checkpoint written)\n"
                             : " (before it could write a checkpoint; it resumes from its last)\n");
    } else {  // a crash or an error, also while the grid stops
      failed_.push_back(ran.run->dir);
      std::string how;
      if (WIFSIGNALED(st)) {  // a crash: the run's log has no error line of its own
        how = killed_by_signal_line(WTERMSIG(st));
        std::ofstream(ran.run->dir + ".log", std::ios::app) << how << "\n";
        how = how.substr(how.find("cdacn train")) + "; ";
      }
      log_ << "cdacn grid: FAILED " << ran.run->dir << " (" << how << "see " << ran.run->dir
           << ".log)\n";
    }
  }

  // A failed run outranks a stop in the exit status: resuming does not mend it.
  int outcome() {
    if (!failed_.empty()) log_ << "cdacn grid: " << failed_.size() << " run(s) failed\n";
    if (!g_grid_stop && !stopped_.empty())
      log_ << "cdacn grid: " << stopped_.size() << " run(s) stopped by a signal sent to them\n";
    if (g_grid_stop || !stopped_.empty())
      log_ << "cdacn grid: stopped; run the same command again to continue\n";
    if (!failed_.empty()) return 1;
    if (g_grid_stop) return 128 + static_cast<int>(g_grid_stop);
    if (!stopped_.empty()) return 1;
    log_ << "cdacn grid: all " << runs_.size() << " runs finished\n";
    return 0;
  }

  const std::vector<GridRun>& runs_;
  const int cpus_;
  std::ostream& log_;
  const std::string exe_;
  std::map<pid_t, Running> running_;
  std::vector<std::string> failed_, stopped_;
  std::size_t next_ = 0, done_ = 0;
  int used_ = 0;
  bool forwarded_ = false;
};

}  // namespace

int LocalBackend::submit(const std::vector<GridRun>& runs, const std::string& grid) {
  log_ << plan_summary(runs, grid, cpus_);
  // One grid per directory, for its whole life; and no run another process still holds.
  create_grid_directory(grid);
  const RunLock grid_lock(grid, "grid directory");
  for (const auto& r : runs)
    if (r.status != RunStatus::Finished) require_unlocked(r, "run the grid again");
  record_grid_runs(grid, runs);
  return Scheduler(runs, cpus_, log_).run();
}

std::vector<RunActivity> LocalBackend::status(const std::string&,
                                              const std::vector<std::string>& dirs) {
  std::vector<RunActivity> out(dirs.size());
  for (std::size_t i = 0; i < dirs.size(); ++i)
    if (const auto pid = RunLock::holder(dirs[i])) {
      out[i].kind = RunActivity::Kind::Running;
      if (*pid > 0) out[i].where = "pid " + std::to_string(*pid);
    }
  return out;
}

int LocalBackend::cancel(const std::string& grid, const std::vector<std::string>&) {
  const auto pid = RunLock::holder(grid);
  if (!pid || *pid <= 0) return 0;
  if (kill(*pid, SIGTERM) != 0)
    throw Error("cannot signal the grid's process " + std::to_string(*pid));
  log_ << "cdacn grid: sent SIGTERM to the local grid (pid " << *pid
       << "); its runs write their checkpoints\n";
  return 1;
}

}  // namespace cdacn::grid
