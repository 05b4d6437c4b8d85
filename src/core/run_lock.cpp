#include "core/run_lock.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <string>

#include "core/error.hpp"
#include "core/file_io.hpp"

namespace cdacn {

namespace fs = std::filesystem;

namespace {
struct flock whole_file(short type) {
  struct flock l {};
  l.l_type = type;
  l.l_whence = SEEK_SET;
  l.l_start = 0;
  l.l_len = 0;  // to the end, however long
  return l;
}

pid_t read_pid(int fd) {
  char buf[32] = {};
  const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
  if (n <= 0) return 0;
  const long v = std::strtol(buf, nullptr, 10);
  return v > 0 ? static_cast<pid_t>(v) : 0;
}

std::string in_use(const char* what, const fs::path& dir, pid_t pid) {
  return std::string(what) + " '" + dir.string() + "' is in use by another cdacn process" +
         (pid > 0 ? " (pid " + std::to_string(pid) + ")" : std::string()) +
         "; wait for it to finish or stop it (it writes a checkpoint on SIGTERM)";
}
}  // namespace

RunLock::RunLock(const fs::path& run_dir, const char* what) {
  const fs::path file = run_dir / kFileName;
  fd_ = ::open(file.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw Error("cannot lock " + std::string(what) + " '" + run_dir.string() +
                "': " + file.string() + ": " + system_reason(errno));
  struct flock l = whole_file(F_WRLCK);
  if (::fcntl(fd_, F_OFD_SETLK, &l) != 0) {
    const int e = errno;
    const pid_t pid = read_pid(fd_);
    ::close(fd_);
    fd_ = -1;
    if (e == EAGAIN || e == EACCES) throw Error(in_use(what, run_dir, pid));
    throw Error("cannot lock " + std::string(what) + " '" + run_dir.string() +
                "': " + system_reason(e));
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  // The pid is information for the refused, not the lock itself: a failure to record it
  // (a full disk) does not stop the run.
  if (::ftruncate(fd_, 0) == 0) (void)write_all(fd_, pid.data(), pid.size());
}

RunLock::RunLock(RunLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }

RunLock::~RunLock() {
  if (fd_ >= 0) ::close(fd_);  // closing the last descriptor releases the lock
}

std::optional<pid_t> RunLock::holder(const fs::path& run_dir) {
  const fs::path file = run_dir / kFileName;
  const int fd = ::open(file.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) return std::nullopt;
  struct flock l = whole_file(F_WRLCK);
  const int rc = ::fcntl(fd, F_OFD_GETLK, &l);
  std::optional<pid_t> out;
  if (rc == 0 && l.l_type != F_UNLCK) out = read_pid(fd);
  ::close(fd);
  return out;
}

}  // namespace cdacn
