#pragma once
// One writer per run directory (docs/training.md, "One writer per run"). `cdacn train` holds
// an exclusive lock on the run directory itself for the whole run, fresh or resumed; a second
// writer (another `train --resume`, a grid started twice, a grid's orphaned child) is refused
// with the pid of the holder. The lock is flock(2) on the directory: the kernel drops it when
// the holder exits however it exits (kill -9 included), so nothing stale ever blocks anyone,
// and no user action short of moving or deleting the run directory itself (which takes the
// run's files with it) lets a second writer in. (Locking a file inside it did not hold:
// deleting the file let a second process lock a new file of the same name.) RUN/.lock only records
// the holder's pid, for the messages; it is not the lock.
#include <sys/types.h>

#include <filesystem>
#include <optional>

namespace cdacn {

class RunLock {
 public:
  static constexpr const char* kFileName = ".lock";

  // Takes the lock of `run_dir` (which must exist) and, unless record_now is false, writes this
  // process's pid into RUN/.lock. Error "run directory 'D' is in use by another cdacn process
  // (pid N)" if it is held (`what` names the directory's kind in messages: a grid locks its
  // root too).
  explicit RunLock(const std::filesystem::path& run_dir, const char* what = "run directory",
                   bool record_now = true);
  ~RunLock();
  RunLock(RunLock&& other) noexcept;
  RunLock& operator=(RunLock&&) = delete;
  RunLock(const RunLock&) = delete;

  // Writes this process's pid into RUN/.lock (information for the refused; a failure to
  // write it, a full disk say, does not stop the run).
  void record_pid() const;

  // Whether `file` is a .lock cdacn writes (empty, or a pid and a newline): a fresh run may
  // take over a directory holding only that, never another tool's file of the same name.
  static bool is_cdacn_lock_file(const std::filesystem::path& file);

  // The pid recorded by the process holding the lock of `run_dir`, or nullopt when no one
  // holds it (or the directory does not exist). Does not keep the lock. (0 when the holder's
  // pid could not be read.)
  static std::optional<pid_t> holder(const std::filesystem::path& run_dir);

 private:
  std::filesystem::path dir_;
  int fd_ = -1;  // the directory, flock(LOCK_EX)
};

}  // namespace cdacn
