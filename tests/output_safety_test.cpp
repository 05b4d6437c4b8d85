// `--force` replaces an earlier output file and nothing else (core/atomic_file.hpp
// require_replaceable, cli/common.hpp check_output_file): a device node, a directory, a named
// pipe or a symbolic link at --out is a one-line error with exit 2, and is left as it was.
// The device is a copy of /dev/null's numbers made inside the test's own folder: no test ever
// aims an output at a system path.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace cdacn {
namespace {

namespace fs = std::filesystem;
using testing::read_file;
using testing::TempDir;

struct Ran {
  int status;
  std::string err;
};
Ran run_cli(const std::string& args, const TempDir& dir) {
  const std::string err = dir.file("stderr");
  const int rc = std::system((std::string(CDACN_BINARY) + " " + args + " >/dev/null 2>" + err).c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, read_file(err)};
}

TEST(Force, NeverReplacesAnythingButARegularFile) {
  TempDir dir;
  std::vector<std::pair<std::string, std::string>> targets;  // path, what the error says
  if (::mknod(dir.file("null").c_str(), S_IFCHR | 0666, makedev(1, 3)) == 0)
    targets.emplace_back(dir.file("null"), "is a character device");
  fs::create_directory(dir.file("folder"));
  targets.emplace_back(dir.file("folder"), "is a directory");
  ASSERT_EQ(::mkfifo(dir.file("pipe").c_str(), 0644), 0);
  targets.emplace_back(dir.file("pipe"), "is a named pipe");
  const std::string victim = dir.write("victim.txt", "not yours");
  fs::create_symlink(victim, dir.file("link.gif"));
  targets.emplace_back(dir.file("link.gif"), "is a symbolic link");
  for (const auto& [target, says] : targets) {
    for (const std::string& command : std::vector<std::string>{
             "render --env acrobot --steps 3 --out " + target + " --force",
             "render --env acrobot --steps 3 --out " + dir.file("ok.gif") + " --png " + target +
                 " --force",
             "record --env acrobot --steps 3 --out " + target + " --force",
             "video --run " + dir.file("no-run") + " --out " + target + " --force"}) {
      const Ran r = run_cli(command, dir);
      EXPECT_EQ(r.status, 2) << command << ": " << r.err;
      EXPECT_NE(r.err.find("cdacn: error: '" + target + "' " + says +
                           ", not a regular file (refusing to replace it)"),
                std::string::npos) << command << ": " << r.err;
      EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    }
  }
  if (fs::exists(dir.file("null"))) EXPECT_TRUE(fs::is_character_file(dir.file("null")));
  EXPECT_TRUE(fs::is_directory(dir.file("folder")));
  EXPECT_TRUE(fs::is_fifo(dir.file("pipe")));
  EXPECT_TRUE(fs::is_symlink(dir.file("link.gif")));
  EXPECT_EQ(read_file(victim), "not yours");
  EXPECT_FALSE(fs::exists(dir.file("ok.gif")));
  // A regular file is what --force is for.
  dir.write("old.gif", "old");
  EXPECT_EQ(run_cli("render --env acrobot --steps 3 --out " + dir.file("old.gif") + " --force", dir)
                .status, 0);
  EXPECT_NE(read_file(dir.file("old.gif")), "old");
}

}  // namespace
}  // namespace cdacn
