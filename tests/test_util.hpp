#pragma once
// Helpers shared by the tests: a fresh temporary directory, whole-file reads, error messages.
#include <sys/mount.h>

#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <iterator>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace cdacn::testing {

// Creates /tmp/<prefix>-XXXXXX and returns its path.
inline std::string make_temp_dir(const std::string& prefix) {
  std::string tmpl = (std::filesystem::temp_directory_path() / (prefix + "-XXXXXX")).string();
  if (!mkdtemp(tmpl.data())) throw std::runtime_error("mkdtemp failed");
  return tmpl;
}

// The file's bytes ("" if it cannot be read).
inline std::string read_file(const std::filesystem::path& p) {
  std::ifstream is(p, std::ios::binary);
  std::stringstream ss;
  ss << is.rdbuf();
  return ss.str();
}

// A temporary directory removed with everything in it when the object goes.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "cdacn-test") : path_(make_temp_dir(prefix)) {}
  ~TempDir() { std::filesystem::remove_all(path_); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(file(name)) << text;
    return file(name);
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// A small file system of its own (a tmpfs of `bytes`) mounted on a fresh temporary directory,
// to fill up on purpose: writes there fail with ENOSPC as on a full disk. Mounting needs root
// (CAP_SYS_ADMIN); mounted() says whether it worked, and tests skip with skip_reason()
// otherwise.
class SmallDisk {
 public:
  explicit SmallDisk(std::size_t bytes) : dir_("cdacn-disk") {
    const std::string options = "size=" + std::to_string(bytes) + ",mode=0755";
    mounted_ = ::mount("tmpfs", dir_.path().c_str(), "tmpfs", 0, options.c_str()) == 0;
    if (!mounted_) reason_ = std::string("cannot mount a tmpfs: ") + std::strerror(errno);
  }
  ~SmallDisk() {
    if (mounted_) ::umount2(dir_.path().c_str(), MNT_DETACH);
  }
  SmallDisk(const SmallDisk&) = delete;
  SmallDisk& operator=(const SmallDisk&) = delete;
  bool mounted() const { return mounted_; }
  const std::string& skip_reason() const { return reason_; }
  std::string file(const std::string& name) const { return dir_.file(name); }
  const std::filesystem::path& path() const { return dir_.path(); }

  // Writes a filler file until the file system is full (every byte taken).
  void fill() {
    std::FILE* f = std::fopen(file(".filler").c_str(), "ab");
    if (!f) return;
    std::setvbuf(f, nullptr, _IONBF, 0);
    const std::string block(4096, 'x');
    while (std::fwrite(block.data(), 1, block.size(), f) == block.size()) {
    }
    while (std::fwrite(block.data(), 1, 1, f) == 1) {
    }
    std::fclose(f);
  }
  void free_up() { std::filesystem::remove(file(".filler")); }

 private:
  TempDir dir_;
  bool mounted_ = false;
  std::string reason_;
};

// The lines of a text, without their newlines.
inline std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

// The message of the cdacn::Error f throws ("" if it throws none): tests compare messages.
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace cdacn::testing
