#include "core/run_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>

#include "core/error.hpp"
#include "core/file_io.hpp"

namespace cdacn {

namespace fs = std::filesystem;

namespace {

pid_t read_pid(const fs::path& dir) {
  const int fd = ::open((dir / RunLock::kFileName).c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) return 0;
  char buf[32] = {};
  const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
  ::close(fd);
  if (n <= 0) return 0;
  const long v = std::strtol(buf, nullptr, 10);
  return v > 0 ? static_cast<pid_t>(v) : 0;
}

std::string in_use(const char* what, const fs::path& dir, pid_t pid) {
  return std::string(what) + " '" + dir.string() + "' is in use by another cdacn process" +
         (pid > 0 ? " (pid " + std::to_string(pid) + ")" : std::string()) +
         "; wait for it to finish or stop it (it writes a checkpoint on SIGTERM)";
}

int open_directory(const fs::path& dir) {
  return ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
}

}  // namespace

RunLock::RunLock(const fs::path& run_dir, const char* what, bool record_now) : dir_(run_dir) {
  fd_ = open_directory(run_dir);
  if (fd_ < 0)
    throw Error("cannot lock " + std::string(what) + " '" + run_dir.string() +
                "': " + system_reason(errno));
  // holder() probes with a shared lock held for an instant: a few tries tell such a probe
  // from a writer that holds the directory.
  int e = 0;
  for (int attempt = 0; attempt < 5; ++attempt) {
    if (::flock(fd_, LOCK_EX | LOCK_NB) == 0) {
      e = 0;
      break;
    }
    e = errno;
    if (e != EWOULDBLOCK) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (e != 0) {
    ::close(fd_);
    fd_ = -1;
    if (e == EWOULDBLOCK) throw Error(in_use(what, run_dir, read_pid(run_dir)));
    throw Error("cannot lock " + std::string(what) + " '" + run_dir.string() +
                "': " + system_reason(e));
  }
  if (record_now) record_pid();
}

void RunLock::record_pid() const {
  const fs::path file = dir_ / kFileName;
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) return;
  const std::string pid = std::to_string(::getpid()) + "\n";
  (void)write_all(fd, pid.data(), pid.size());
  ::close(fd);
}

bool RunLock::is_cdacn_lock_file(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(fs::symlink_status(file, ec))) return false;
  const int fd = ::open(file.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) return false;
  char buf[32] = {};
  const ssize_t n = ::pread(fd, buf, sizeof buf, 0);
  ::close(fd);
  if (n == 0) return true;
  if (n < 2 || n == static_cast<ssize_t>(sizeof buf) || buf[n - 1] != '\n') return false;
  for (ssize_t i = 0; i + 1 < n; ++i)
    if (buf[i] < '0' || buf[i] > '9') return false;
  return true;
}

RunLock::RunLock(RunLock&& other) noexcept : dir_(std::move(other.dir_)), fd_(other.fd_) {
  other.fd_ = -1;
}

RunLock::~RunLock() {
  if (fd_ >= 0) ::close(fd_);  // closing the last descriptor releases the lock
}

std::optional<pid_t> RunLock::holder(const fs::path& run_dir) {
  const int fd = open_directory(run_dir);
  if (fd < 0) return std::nullopt;
  std::optional<pid_t> out;
  if (::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK) out = read_pid(run_dir);
  ::close(fd);  // releases the probe's shared lock, if it got one
  return out;
}

}  // namespace cdacn
