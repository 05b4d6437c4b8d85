#include "core/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <exception>
#include <string>
#include <system_error>

#include "core/error.hpp"

namespace cdacn {

namespace fs = std::filesystem;

namespace {
// Error messages are one line (core/error.hpp): keep the first line of a nested message.
std::string first_line(const std::string& s) { return s.substr(0, s.find('\n')); }

const char* kind_of(fs::file_type t) {
  switch (t) {
    case fs::file_type::directory: return "directory";
    case fs::file_type::symlink: return "symbolic link";
    case fs::file_type::block: return "block device";
    case fs::file_type::character: return "character device";
    case fs::file_type::fifo: return "named pipe";
    case fs::file_type::socket: return "socket";
    default: return "special file";
  }
}
}  // namespace

fs::path temporary_path(const fs::path& target) { return target.string() + ".tmp"; }

void require_replaceable(const fs::path& path) {
  std::error_code ec;
  const fs::file_status st = fs::symlink_status(path, ec);
  if (ec || st.type() == fs::file_type::not_found || st.type() == fs::file_type::regular) return;
  throw Error("'" + path.string() + "' is a " + kind_of(st.type()) +
              ", not a regular file (refusing to replace it)");
}

AtomicFile::AtomicFile(fs::path target)
    : target_(std::move(target)), tmp_(temporary_path(target_)) {
  require_replaceable(target_);
  // A leftover temporary (a killed writer's) is removed, never written through: unlink does
  // not follow a symbolic link, and O_EXCL | O_NOFOLLOW create a new file or fail.
  if (fs::symlink_status(tmp_).type() == fs::file_type::directory)
    throw Error("cannot write '" + target_.string() + "': '" + tmp_.string() + "' is a directory");
  ::unlink(tmp_.c_str());
  fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw Error("cannot write '" + target_.string() + "': cannot create '" + tmp_.string() +
                "': " + system_reason(errno));
  buf_ = std::make_unique<FdStreamBuf>(fd_);
  out_ = std::make_unique<std::ostream>(buf_.get());
  open_ = true;
}

AtomicFile::~AtomicFile() { discard(); }

void AtomicFile::discard() noexcept {
  if (!open_) return;
  open_ = false;
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  ::unlink(tmp_.c_str());
}

void AtomicFile::fail(const std::string& why) {
  discard();
  throw Error("cannot write '" + target_.string() + "': " + why);
}

void AtomicFile::commit() {
  if (!open_) fail("commit() after the file was committed or discarded");
  out_->flush();
  if (const int e = buf_->flush_and_error()) fail(system_reason(e));
  if (::fsync(fd_) != 0) fail(system_reason(errno));
  const int rc = ::close(fd_);
  fd_ = -1;
  if (rc != 0) fail(system_reason(errno));
  try {
    require_replaceable(target_);  // again: something may have appeared there meanwhile
  } catch (const Error& e) {
    fail(e.what());
  }
  std::error_code ec;
  fs::rename(tmp_, target_, ec);
  if (ec) fail("cannot rename '" + tmp_.string() + "' into place: " + ec.message());
  open_ = false;
  sync_directory(target_.parent_path());
}

void write_file_atomically(const fs::path& target, std::string_view contents) {
  write_file_atomically(target, [&](std::ostream& os) {
    os.write(contents.data(), static_cast<std::streamsize>(contents.size()));
  });
}

void write_file_atomically(const fs::path& target,
                           const std::function<void(std::ostream&)>& write) {
  AtomicFile file(target);
  try {
    write(file.stream());
  } catch (const std::exception& e) {
    file.fail(first_line(e.what()));
  }
  if (!file.stream()) file.fail("the writer left its stream failed");
  file.commit();
}

}  // namespace cdacn
