#pragma once
// Checked writes on POSIX file descriptors (docs/training.md, "What a checkpoint guarantees").
// A full disk or an I/O error must become one line naming the file and the system's reason
// ("No space left on device"), never an abort and never a silently short file:
//  - FdStreamBuf is a std::streambuf that records the first failed write(2) instead of failing
//    the stream. LibTorch's zip writer throws from a destructor when its stream goes bad, which
//    aborts the process; with this buffer the writer finishes and the caller sees the error.
//  - AppendFile appends rows to a log and throws at the first failed write.
// Both call fsync(2) when asked, so "written" means on the disk, not in the page cache.
#include <cstdint>
#include <filesystem>
#include <streambuf>
#include <string>
#include <string_view>
#include <vector>

namespace cdacn {

// strerror(errnum), e.g. "No space left on device".
std::string system_reason(int errnum);

class FdStreamBuf : public std::streambuf {
 public:
  explicit FdStreamBuf(int fd);
  FdStreamBuf(const FdStreamBuf&) = delete;
  FdStreamBuf& operator=(const FdStreamBuf&) = delete;

  // Writes what is buffered; the first errno of a failed write, 0 if every write succeeded.
  int flush_and_error();
  int error() const { return error_; }

 protected:
  int_type overflow(int_type ch) override;
  std::streamsize xsputn(const char* s, std::streamsize n) override;
  int sync() override;

 private:
  void write_out(const char* data, std::size_t n);  // records errno instead of throwing

  int fd_;
  int error_ = 0;
  std::vector<char> buffer_;
};

// Opens `path` for appending rows (creating it; `truncate` empties it first). Every write
// goes straight to the file; a failed or short write throws Error
// "cannot write '<path>': <reason>".
class AppendFile {
 public:
  AppendFile(std::filesystem::path path, bool truncate);
  ~AppendFile();
  AppendFile(const AppendFile&) = delete;
  AppendFile& operator=(const AppendFile&) = delete;

  void write(std::string_view bytes);
  void sync();  // fsync: what was written survives a crash of the machine
  std::uintmax_t size() const;
  const std::filesystem::path& path() const { return path_; }

 private:
  [[noreturn]] void fail(int errnum) const;

  std::filesystem::path path_;
  int fd_ = -1;
};

// fsync of a directory, so a rename or a new file in it survives a crash. Error naming the
// directory on failure.
void sync_directory(const std::filesystem::path& dir);

// The non-empty lines of a text file, without their newlines ({} if it cannot be read).
std::vector<std::string> nonempty_lines(const std::filesystem::path& path);

// An input file that must be a regular file: a FIFO would block its reader forever, a device
// or socket never end. Error "<what> '<path>' is not a regular file (...)" for anything else
// that exists there (a symbolic link to a regular file is fine); a missing path is left to the
// caller's own message.
void require_regular_input(const std::filesystem::path& path, const std::string& what);

// Writes all of `bytes` to `fd`, retrying on EINTR and short writes. 0 or the failing errno.
int write_all(int fd, const char* bytes, std::size_t n);

}  // namespace cdacn
