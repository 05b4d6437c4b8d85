#include "core/atomic_file.hpp"

#include <cerrno>
#include <cstring>
#include <exception>
#include <string>
#include <system_error>

#include "core/error.hpp"

namespace cdacn {

namespace fs = std::filesystem;

namespace {
// Error messages are one line (core/error.hpp): keep the first line of a nested message.
std::string first_line(const std::string& s) { return s.substr(0, s.find('\n')); }
}  // namespace

fs::path temporary_path(const fs::path& target) { return target.string() + ".tmp"; }

AtomicFile::AtomicFile(fs::path target) : target_(std::move(target)), tmp_(temporary_path(target_)) {
  errno = 0;
  out_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!out_) {
    const int saved = errno;
    throw Error("cannot write '" + target_.string() + "': cannot create '" + tmp_.string() +
                "'" + (saved != 0 ? std::string(": ") + std::strerror(saved) : std::string()));
  }
  open_ = true;
}

AtomicFile::~AtomicFile() { discard(); }

void AtomicFile::discard() noexcept {
  if (!open_) return;
  open_ = false;
  if (out_.is_open()) out_.close();
  std::error_code ec;
  fs::remove(tmp_, ec);
}

void AtomicFile::fail(const std::string& why) {
  discard();
  throw Error("cannot write '" + target_.string() + "': " + why);
}

void AtomicFile::commit() {
  if (!open_) fail("commit() after the file was committed or discarded");
  out_.flush();
  out_.close();  // sets failbit if the final write-back fails
  if (!out_) fail("writing '" + tmp_.string() + "' failed (disk full?)");
  std::error_code ec;
  fs::rename(tmp_, target_, ec);
  if (ec) fail("cannot rename '" + tmp_.string() + "' into place: " + ec.message());
  open_ = false;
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
  if (!file.stream()) file.fail("writing '" + file.temporary().string() + "' failed (disk full?)");
  file.commit();
}

}  // namespace cdacn
