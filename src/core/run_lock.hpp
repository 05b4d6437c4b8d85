#pragma once
// One writer per run directory (docs/training.md, "One writer per run"). `cdacn train` holds
// an exclusive lock on RUN/.lock for the whole run, fresh or resumed; a second writer (another
// `train --resume`, a grid started twice, a grid's orphaned child) is refused with the pid of
// the holder. The lock is an open-file-description lock (fcntl F_OFD_SETLK): the kernel drops
// it when the holder exits however it exits (kill -9 included), so a stale .lock file never
// blocks anyone, and it can be tested without being taken (F_OFD_GETLK), which is how `cdacn
// grid` checks its runs before it starts any. The file is never deleted: deleting a lock file
// lets two processes lock two different files of the same name.
#include <sys/types.h>

#include <filesystem>
#include <optional>

namespace cdacn {

class RunLock {
 public:
  static constexpr const char* kFileName = ".lock";

  // Takes the lock of `run_dir` (which must exist) and writes this process's pid into the
  // file. Error "run directory 'D' is in use by another cdacn process (pid N)" if it is held
  // (`what` names the directory's kind in messages: a grid locks its root too).
  explicit RunLock(const std::filesystem::path& run_dir, const char* what = "run directory");
  ~RunLock();
  RunLock(RunLock&& other) noexcept;
  RunLock& operator=(RunLock&&) = delete;
  RunLock(const RunLock&) = delete;

  // The pid recorded by the process holding the lock of `run_dir`, or nullopt when no one
  // holds it (or there is no lock file). Does not take the lock. (0 when the holder's pid
  // could not be read.)
  static std::optional<pid_t> holder(const std::filesystem::path& run_dir);

 private:
  int fd_ = -1;
};

}  // namespace cdacn
