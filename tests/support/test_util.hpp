#pragma once
// Helpers shared by the tests: a fresh temporary directory, whole-file reads, error messages.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mount.h>
#include <sys/wait.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "core/error.hpp"

extern char** environ;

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

// A temporary directory removed with everything in it when the object goes, however the test
// ends (a failed ASSERT returns early; the destructor still runs). Every test that writes files
// makes one of these: tests write only inside folders they made.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "cdacn-test") : path_(make_temp_dir(prefix)) {}
  ~TempDir() { std::filesystem::remove_all(path_); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(file(name), std::ios::binary) << text;
    return file(name);
  }
  const std::filesystem::path& path() const { return path_; }
  // The names of what it holds, in directory order.
  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& e : std::filesystem::directory_iterator(path_))
      out.push_back(e.path().filename().string());
    return out;
  }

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

// What a process started by run_process did.
struct Process {
  int status = -1;  // exit status; -signal if killed
  std::string out, err;
  bool timed_out = false;
};

// Runs `argv` (argv[0] a path) with stdin from /dev/null and stdout / stderr into
// `dir`/.stdout and .stderr; `extra_env` ("NAME=value") comes before the inherited environment
// (so it wins). Killed with SIGKILL after `limit` (timed_out set).
inline Process run_process(std::vector<std::string> argv_s, const std::filesystem::path& dir,
                           const std::vector<std::string>& extra_env = {},
                           std::chrono::seconds limit = std::chrono::seconds(600)) {
  std::vector<std::string> env_s = extra_env;
  for (char** e = environ; *e; ++e) env_s.push_back(*e);
  std::vector<char*> argv, envp;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);
  const std::string out = (dir / ".stdout").string(), err = (dir / ".stderr").string();
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv_s[0].c_str(), &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error("posix_spawn failed for " + argv_s[0]);
  Process r;
  const auto deadline = std::chrono::steady_clock::now() + limit;
  int ws = 0;
  while (waitpid(pid, &ws, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > deadline) {
      kill(pid, SIGKILL);  // the process this test started
      waitpid(pid, &ws, 0);
      r.timed_out = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  r.status = WIFEXITED(ws) ? WEXITSTATUS(ws) : -WTERMSIG(ws);
  r.out = read_file(out);
  r.err = read_file(err);
  return r;
}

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
