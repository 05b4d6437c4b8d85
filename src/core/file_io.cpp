#include "core/file_io.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>

#include "core/error.hpp"

namespace cdacn {

namespace fs = std::filesystem;

std::string system_reason(int errnum) { return std::strerror(errnum); }

int write_all(int fd, const char* bytes, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, bytes, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    if (w == 0) return EIO;
    bytes += w;
    n -= static_cast<std::size_t>(w);
  }
  return 0;
}

FdStreamBuf::FdStreamBuf(int fd) : fd_(fd), buffer_(1 << 16) {
  setp(buffer_.data(), buffer_.data() + buffer_.size());
}

void FdStreamBuf::write_out(const char* data, std::size_t n) {
  if (error_ != 0 || n == 0) return;  // after a failure the rest is dropped, error_ kept
  error_ = write_all(fd_, data, n);
}

int FdStreamBuf::flush_and_error() {
  write_out(pbase(), static_cast<std::size_t>(pptr() - pbase()));
  setp(buffer_.data(), buffer_.data() + buffer_.size());
  return error_;
}

FdStreamBuf::int_type FdStreamBuf::overflow(int_type ch) {
  flush_and_error();
  if (!traits_type::eq_int_type(ch, traits_type::eof())) {
    *pptr() = traits_type::to_char_type(ch);
    pbump(1);
  }
  return traits_type::not_eof(ch);  // never fails the stream: error() tells
}

std::streamsize FdStreamBuf::xsputn(const char* s, std::streamsize n) {
  const auto room = epptr() - pptr();
  if (n <= room) {
    std::memcpy(pptr(), s, static_cast<std::size_t>(n));
    pbump(static_cast<int>(n));
    return n;
  }
  flush_and_error();
  if (n < static_cast<std::streamsize>(buffer_.size())) {
    std::memcpy(pptr(), s, static_cast<std::size_t>(n));
    pbump(static_cast<int>(n));
  } else {
    write_out(s, static_cast<std::size_t>(n));  // large blocks (tensors) bypass the buffer
  }
  return n;
}

int FdStreamBuf::sync() {
  flush_and_error();
  return 0;
}

AppendFile::AppendFile(fs::path path, bool truncate) : path_(std::move(path)) {
  const int flags = O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC | (truncate ? O_TRUNC : 0);
  fd_ = ::open(path_.c_str(), flags, 0644);
  if (fd_ < 0) fail(errno);
}

AppendFile::~AppendFile() {
  if (fd_ >= 0) ::close(fd_);
}

void AppendFile::fail(int errnum) const {
  throw Error("cannot write '" + path_.string() + "': " + system_reason(errnum));
}

void AppendFile::write(std::string_view bytes) {
  if (const int e = write_all(fd_, bytes.data(), bytes.size())) fail(e);
}

void AppendFile::sync() {
  if (::fsync(fd_) != 0) fail(errno);
}

std::uintmax_t AppendFile::size() const {
  struct stat st {};
  if (::fstat(fd_, &st) != 0) fail(errno);
  return static_cast<std::uintmax_t>(st.st_size);
}

void sync_directory(const fs::path& dir) {
  const fs::path d = dir.empty() ? fs::path(".") : dir;
  const int fd = ::open(d.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw Error("cannot open directory '" + d.string() + "': " + system_reason(errno));
  const int rc = ::fsync(fd);
  const int saved = errno;
  ::close(fd);
  if (rc != 0) throw Error("cannot sync directory '" + d.string() + "': " + system_reason(saved));
}

std::vector<std::string> nonempty_lines(const std::filesystem::path& path) {
  std::vector<std::string> lines;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) lines.push_back(line);
  return lines;
}

void require_regular_input(const std::filesystem::path& path, const std::string& what) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  // Missing or unreadable: the caller's own open says so.
  if (ec || std::filesystem::is_regular_file(st)) return;
  const char* kind = std::filesystem::is_directory(st) ? "a directory"
                     : std::filesystem::is_fifo(st)    ? "a FIFO, which would block its reader"
                     : std::filesystem::is_socket(st)  ? "a socket"
                     : std::filesystem::is_block_file(st) || std::filesystem::is_character_file(st)
                         ? "a device"
                         : "not a file";
  throw Error(what + " '" + path.string() + "' is not a regular file (" + kind + ")");
}

}  // namespace cdacn
