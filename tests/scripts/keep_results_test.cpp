// scripts/keep-results.sh: finished runs' small files are kept with the grid's layout, nothing
// else is copied, and nothing already kept is overwritten.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "test_util.hpp"

namespace {

namespace fs = std::filesystem;
using cdacn::testing::read_file;

int keep(const fs::path& grid, const fs::path& dest) {
  const std::string cmd = std::string(CDACN_SOURCE_DIR) + "/scripts/keep-results.sh '" +
                          grid.string() + "' '" + dest.string() + "' 2>/dev/null";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(KeepResults, CopiesFinishedRunsSmallFilesOnlyAndNeverOverwrites) {
  const cdacn::testing::TempDir tmp("cdacn-keep");
  const fs::path grid = tmp.path() / "grid", dest = tmp.path() / "results";
  const fs::path done = grid / "acrobot-state/C-DACN-S/seed0";
  const fs::path live = grid / "acrobot-state/C-DACN-S/seed1";
  for (const fs::path& run : {done, live}) {
    fs::create_directories(run / "checkpoint");
    for (const char* f : {"config.toml", "metrics.csv", "episodes.csv", "timing.csv"})
      tmp.write((run / f).lexically_relative(tmp.path()).string(), std::string(f) + "\n");
    tmp.write((run / "checkpoint/replay.bin").lexically_relative(tmp.path()).string(), "big");
  }
  tmp.write((done / "model.pt").lexically_relative(tmp.path()).string(), "model");
  tmp.write((done / "learner.txt").lexically_relative(tmp.path()).string(), "fused\n");

  ASSERT_EQ(keep(grid, dest), 0);
  const fs::path kept = dest / "acrobot-state/C-DACN-S/seed0";
  EXPECT_EQ(read_file(kept / "metrics.csv"), "metrics.csv\n");
  EXPECT_TRUE(fs::exists(kept / "timing.csv"));
  EXPECT_EQ(read_file(kept / "learner.txt"), "fused\n");  // kept where the run wrote one
  EXPECT_FALSE(fs::exists(kept / "model.pt"));
  EXPECT_FALSE(fs::exists(kept / "checkpoint"));
  EXPECT_FALSE(fs::exists(dest / "acrobot-state/C-DACN-S/seed1"));  // unfinished

  EXPECT_EQ(keep(grid, dest), 0);  // again: identical files are fine
  tmp.write((kept / "metrics.csv").lexically_relative(tmp.path()).string(), "edited\n");
  EXPECT_EQ(keep(grid, dest), 2);  // differs: refused, left as it was
  EXPECT_EQ(read_file(kept / "metrics.csv"), "edited\n");
  EXPECT_EQ(keep(tmp.path() / "nowhere", dest), 2);
}

}  // namespace
