#include "core/subprocess.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "core/error.hpp"

extern char** environ;

namespace cdacn {

namespace {

using Clock = std::chrono::steady_clock;

// The time limit as a point in time; nullopt for none.
std::optional<Clock::time_point> deadline_after(double seconds) {
  if (!(seconds > 0)) return std::nullopt;
  return Clock::now() +
         std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}

// Milliseconds for poll() until `deadline` (-1: wait without a limit), capped at a minute.
int poll_timeout_ms(const std::optional<Clock::time_point>& deadline) {
  if (!deadline) return -1;
  const auto left =
      std::chrono::duration_cast<std::chrono::milliseconds>(*deadline - Clock::now()).count();
  return static_cast<int>(std::clamp<long long>(left + 1, 0, 60'000));
}

bool passed(const std::optional<Clock::time_point>& deadline) {
  return deadline && Clock::now() >= *deadline;
}

// The read ends of the program's output pipes (-1 for one it does not have), closed when done.
struct Pipes {
  int out = -1, err = -1;
  void close_all() {
    for (int* fd : {&out, &err})
      if (*fd >= 0) {
        close(*fd);
        *fd = -1;
      }
  }
};

// Reads the pipes into `out` and `err` until the program closes them or `deadline` passes
// (true then).
bool collect(Pipes& pipes, std::string& out, std::string& err,
             const std::optional<Clock::time_point>& deadline) {
  pollfd fds[2] = {{pipes.out, POLLIN, 0}, {pipes.err, POLLIN, 0}};
  std::string* sinks[2] = {&out, &err};
  int open_fds = (pipes.out >= 0) + (pipes.err >= 0);
  char buf[4096];
  while (open_fds > 0) {
    if (passed(deadline)) return true;
    const int ready = poll(fds, 2, poll_timeout_ms(deadline));
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) break;
    if (ready == 0) continue;  // the deadline is checked at the top
    for (int i = 0; i < 2; ++i) {
      if (fds[i].fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const ssize_t n = read(fds[i].fd, buf, sizeof buf);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        fds[i].fd = -1;  // poll() skips a negative descriptor
        --open_fds;
      } else {
        sinks[i]->append(buf, static_cast<std::size_t>(n));
      }
    }
  }
  return false;
}

// Waits for the program to exit within `deadline` (it may close its output and go on); false
// if the deadline passed first.
bool reap(pid_t pid, int& status, const std::optional<Clock::time_point>& deadline) {
  while (true) {
    const pid_t r = waitpid(pid, &status, deadline ? WNOHANG : 0);
    if (r == pid) return true;
    if (r < 0 && errno != EINTR) return true;  // not ours to wait for any more
    if (passed(deadline)) return false;
    if (r == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

// Starts `program` with stdin from /dev/null and the output as `options` says; Error if it
// cannot be started.
pid_t spawn(const std::string& program, const std::vector<std::string>& argv,
            const ProgramOptions& options, Pipes& pipes) {
  int out_fd[2] = {-1, -1}, err_fd[2] = {-1, -1};
  const auto fail = [&](const std::string& why) {
    for (int fd : {out_fd[0], out_fd[1], err_fd[0], err_fd[1]})
      if (fd >= 0) close(fd);
    throw Error(why);
  };
  if (options.capture_output && pipe2(out_fd, O_CLOEXEC) != 0)
    fail("cannot run " + argv[0] + ": " + std::strerror(errno));
  if (!options.merge_error && pipe2(err_fd, O_CLOEXEC) != 0)
    fail("cannot run " + argv[0] + ": " + std::strerror(errno));
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  if (!options.directory.empty())
    posix_spawn_file_actions_addchdir_np(&fa, options.directory.c_str());
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  if (options.capture_output)
    posix_spawn_file_actions_adddup2(&fa, out_fd[1], 1);
  else
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  if (options.merge_error)
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
  else
    posix_spawn_file_actions_adddup2(&fa, err_fd[1], 2);
  std::vector<std::string> args = argv;
  std::vector<char*> cargs;
  for (auto& a : args) cargs.push_back(a.data());
  cargs.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, program.c_str(), &fa, nullptr, cargs.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  for (int* fd : {&out_fd[1], &err_fd[1]})
    if (*fd >= 0) {
      close(*fd);
      *fd = -1;
    }
  if (rc != 0) fail("cannot run '" + program + "': " + std::strerror(rc));
  pipes.out = out_fd[0];
  pipes.err = err_fd[0];
  return pid;
}

}  // namespace

std::optional<std::string> find_on_path(const std::string& program) {
  if (program.find('/') != std::string::npos)
    return access(program.c_str(), X_OK) == 0 ? std::optional<std::string>(program) : std::nullopt;
  const char* path = std::getenv("PATH");
  const std::string dirs = path ? path : "/usr/bin:/bin";
  std::size_t start = 0;
  while (start <= dirs.size()) {
    const std::size_t colon = dirs.find(':', start);
    const std::string dir = dirs.substr(start, colon == std::string::npos ? colon : colon - start);
    const std::string candidate = (dir.empty() ? "." : dir) + "/" + program;
    if (access(candidate.c_str(), X_OK) == 0) return candidate;
    if (colon == std::string::npos) break;
    start = colon + 1;
  }
  return std::nullopt;
}

ProgramResult run_program(const std::vector<std::string>& argv, double timeout_seconds) {
  ProgramOptions options;
  options.timeout_seconds = timeout_seconds;
  return run_program(argv, options);
}

ProgramResult run_program(const std::vector<std::string>& argv, const ProgramOptions& options) {
  if (argv.empty()) throw Error("run_program: no program");
  const auto program = find_on_path(argv[0]);
  if (!program) throw Error("'" + argv[0] + "' not found on PATH");
  const auto deadline = deadline_after(options.timeout_seconds);
  Pipes pipes;
  const pid_t pid = spawn(*program, argv, options, pipes);
  ProgramResult result;
  result.timed_out = collect(pipes, result.out, result.err, deadline);
  pipes.close_all();
  int status = 0;
  if (!result.timed_out && !reap(pid, status, deadline)) result.timed_out = true;
  if (result.timed_out) {
    kill(pid, SIGKILL);  // the program this call started
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
  }
  result.signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return result;
}

}  // namespace cdacn
