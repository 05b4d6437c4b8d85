#pragma once
// Writing a file so that it is either the old file or the complete new one, never a partial
// one: results, demonstrations, videos and checkpoints are read back by later commands, and a
// run killed mid-write must not leave a truncated file under the final name (docs/training.md,
// "Checkpoints and resume": a kill at any moment leaves complete files).
//
// The bytes go to "<target>.tmp" in the same directory (so the final rename stays on one file
// system and is atomic) through a core/file_io.hpp FdStreamBuf, which records the first failed
// write instead of failing the stream; commit() checks it, fsyncs and closes the temporary,
// renames it over the target and fsyncs the directory. On any failure the temporary is
// removed and cdacn::Error is thrown with one line naming the target and the system's reason
// ("No space left on device"). The target's directory must exist, and the target must be a
// regular file or absent: a device, directory, socket or symbolic link under the target's name
// is an Error, never replaced (`--force` means "replace my earlier output", nothing else).
#include <filesystem>
#include <functional>
#include <memory>
#include <ostream>
#include <string>
#include <string_view>

#include "core/file_io.hpp"

namespace cdacn {

// "<target>.tmp", the temporary every atomic write of `target` goes through.
std::filesystem::path temporary_path(const std::filesystem::path& target);

// Error "'<path>' is a <kind>, not a regular file (refusing to replace it)" unless `path` is
// absent or a regular file (not followed through a symbolic link).
void require_replaceable(const std::filesystem::path& path);

// Writes `contents` to `target` atomically.
void write_file_atomically(const std::filesystem::path& target, std::string_view contents);

// Calls `write` with a binary stream on the temporary, then commits as above. An exception
// from `write`, or a stream it leaves failed, is an Error naming the target (the message of
// the exception is kept after it) and the target is left as it was.
void write_file_atomically(const std::filesystem::path& target,
                           const std::function<void(std::ostream&)>& write);

// The same for a writer that lives longer than one call (a GIF grows frame by frame): the
// constructor creates the temporary, commit() finishes the file, and destruction without
// commit() removes the temporary so nothing appears under the target.
class AtomicFile {
 public:
  explicit AtomicFile(std::filesystem::path target);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ostream& stream() { return *out_; }
  const std::filesystem::path& target() const { return target_; }
  const std::filesystem::path& temporary() const { return tmp_; }

  // Flushes and checks every write, fsyncs and closes the temporary, renames it over the
  // target and fsyncs the directory. Error naming the target and the reason (temporary
  // removed, target untouched) on failure. Once only.
  void commit();
  // Removes the temporary without touching the target (what the destructor does).
  void discard() noexcept;

  // Removes the temporary and throws Error "cannot write '<target>': <why>".
  [[noreturn]] void fail(const std::string& why);

 private:
  std::filesystem::path target_, tmp_;
  int fd_ = -1;
  std::unique_ptr<FdStreamBuf> buf_;
  std::unique_ptr<std::ostream> out_;
  bool open_ = false;  // the temporary exists and is ours to remove
};

}  // namespace cdacn
