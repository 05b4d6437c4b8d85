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
  const int rc =
      std::system((std::string(CDACN_BINARY) + " " + args + " >/dev/null 2>" + err).c_str());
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
                std::string::npos)
          << command << ": " << r.err;
      EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    }
  }
  if (fs::exists(dir.file("null"))) {
    EXPECT_TRUE(fs::is_character_file(dir.file("null")));
  }
  EXPECT_TRUE(fs::is_directory(dir.file("folder")));
  EXPECT_TRUE(fs::is_fifo(dir.file("pipe")));
  EXPECT_TRUE(fs::is_symlink(dir.file("link.gif")));
  EXPECT_EQ(read_file(victim), "not yours");
  EXPECT_FALSE(fs::exists(dir.file("ok.gif")));
  // A regular file is what --force is for.
  dir.write("old.gif", "old");
  EXPECT_EQ(run_cli("render --env acrobot --steps 3 --out " + dir.file("old.gif") + " --force", dir)
                .status,
            0);
  EXPECT_NE(read_file(dir.file("old.gif")), "old");
}

// bench --json has no --force: it refuses anything at the name, and calls what is not a
// regular file by its kind, before the bench runs. A dangling symbolic link used to be written
// through (an ofstream follows it and creates its target).
TEST(JsonOutput, BenchRefusesEveryKindOfNonRegularFileBeforeItRuns) {
  TempDir dir;
  std::vector<std::pair<std::string, std::string>> targets;  // path, what the error says
  if (::mknod(dir.file("null").c_str(), S_IFCHR | 0666, makedev(1, 3)) == 0)
    targets.emplace_back(dir.file("null"), "is a character device");
  ASSERT_EQ(::mkfifo(dir.file("pipe").c_str(), 0644), 0);
  targets.emplace_back(dir.file("pipe"), "is a named pipe");
  const std::string victim = dir.write("victim.txt", "not yours");
  fs::create_symlink(victim, dir.file("link.json"));
  targets.emplace_back(dir.file("link.json"), "is a symbolic link");
  fs::create_symlink(dir.file("created-through-the-link.json"), dir.file("dangling.json"));
  targets.emplace_back(dir.file("dangling.json"), "is a symbolic link");
  for (const auto& [target, says] : targets) {
    const Ran r =
        run_cli("bench --only replay --observation state --repeats 1 --json " + target, dir);
    EXPECT_EQ(r.status, 2) << target << ": " << r.err;
    EXPECT_EQ(r.err, "cdacn: error: --json: '" + target + "' " + says +
                         ", not a regular file (refusing to replace it)\n")
        << target;
  }
  EXPECT_FALSE(fs::exists(dir.file("created-through-the-link.json")));
  EXPECT_TRUE(fs::is_symlink(dir.file("dangling.json")));
  EXPECT_EQ(read_file(victim), "not yours");
  EXPECT_TRUE(fs::is_fifo(dir.file("pipe")));
  // A new name is written, whole, through the atomic writer (no temporary left beside it).
  const std::string json = dir.file("bench.json");
  ASSERT_EQ(
      run_cli("bench --only replay --observation state --repeats 1 --json " + json, dir).status, 0);
  EXPECT_NE(read_file(json).find("\"replay_bytes_per_transition\""), std::string::npos);
  EXPECT_FALSE(fs::exists(json + ".tmp"));
}

}  // namespace
}  // namespace cdacn
