// The error contract of the `cdacn` binary (one "cdacn: error:" line, exit 2, reported before
// anything is printed or created) for inputs that used to slip through: wrong TOML types, an
// empty or partial recorded config, a directory as --config, unstable settings, LibTorch's
// errors and allocation failures, non-finite rollouts, a read-only demo folder, numbers beyond
// their type, and bench options that failed only after the bench had run.
//
// Each launch is a real process (CDACN_BINARY) with stdout and stderr captured to files, and
// killed if it runs past a limit (the old behaviour of some of these inputs was to train).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/mount.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "test_util.hpp"

namespace fs = std::filesystem;
using cdacn::testing::lines_of;
using cdacn::testing::read_file;
using cdacn::testing::TempDir;

namespace {

using Result = cdacn::testing::Process;

std::string describe(const Result& r) {
  return "exit " + std::to_string(r.status) + (r.timed_out ? " (killed: too slow)" : "") +
         "\n--- stdout:\n" + r.out.substr(0, 2000) + "--- stderr:\n" + r.err.substr(0, 2000);
}

// Runs `argv` (argv[0] a path), killed after `limit`.
Result run_argv(std::vector<std::string> argv, const TempDir& scratch,
                std::chrono::seconds limit = std::chrono::seconds(120)) {
  return cdacn::testing::run_process(std::move(argv), scratch.path(), {}, limit);
}

Result run(std::vector<std::string> args, const TempDir& scratch,
           std::chrono::seconds limit = std::chrono::seconds(120)) {
  args.insert(args.begin(), CDACN_BINARY);
  return run_argv(std::move(args), scratch, limit);
}

// The contract for bad input: exit 2, nothing on stdout, exactly one error line on stderr that
// contains every one of `says`.
void expect_one_error(const Result& r, const std::vector<std::string>& says,
                      const std::string& what) {
  EXPECT_FALSE(r.timed_out) << what << "\n" << describe(r);
  EXPECT_EQ(r.status, 2) << what << "\n" << describe(r);
  EXPECT_EQ(r.out, "") << what;
  const auto lines = lines_of(r.err);
  ASSERT_EQ(lines.size(), 1u) << what << "\n" << describe(r);
  EXPECT_EQ(lines[0].rfind("cdacn: error: ", 0), 0u) << what << "\n" << r.err;
  for (const auto& s : says)
    EXPECT_NE(r.err.find(s), std::string::npos) << what << "\nwanted '" << s << "' in " << r.err;
}

}  // namespace

// Item: TOML values of the wrong type were coerced to text and accepted.
TEST(CliErrors, WrongTomlTypesInAConfigAreOneLineErrors) {
  TempDir dir("cdacn-clierr");
  struct Case {
    std::string toml;
    std::vector<std::string> says;
  };
  const std::vector<Case> cases = {
      {"[run]\niterations = \"3000\"\n",
       {"line 2 (run.iterations): \"3000\" is a string, not an integer"}},
      {"[run]\niterations = 3000.0\n",
       {"line 2 (run.iterations): 3000.0 is a float, not an integer"}},
      {"[agent]\nconsolidated = 1\n", {"(agent.consolidated): 1 is an integer, not a boolean"}},
      {"[agent]\ngamma = \"0.9\"\n", {"(agent.gamma): \"0.9\" is a string, not a number"}},
      {"[env]\nmax_episode_steps = 10.0\n", {"(env.max_episode_steps): 10.0 is a float"}},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const std::string file = dir.write("c" + std::to_string(i) + ".toml", cases[i].toml);
    std::vector<std::string> says = cases[i].says;
    says.push_back("config " + file + " ");
    expect_one_error(run({"train", "--config", file, "--print-config"}, dir), says, cases[i].toml);
  }
}

// Item: --config DIR was read as an empty config; a device likewise.
TEST(CliErrors, ConfigMustBeARegularFile) {
  TempDir dir("cdacn-clierr");
  fs::create_directories(dir.file("cfgdir"));
  expect_one_error(run({"train", "--config", dir.file("cfgdir"), "--print-config"}, dir),
                   {"'" + dir.file("cfgdir") + "' is a directory, not a TOML file"}, "a directory");
  expect_one_error(run({"train", "--config", "/dev/null", "--print-config"}, dir),
                   {"'/dev/null' is not a regular file"}, "a device");
  expect_one_error(run({"train", "--config", dir.file("none.toml"), "--print-config"}, dir),
                   {"'" + dir.file("none.toml") + "' does not exist"}, "missing");
}

// Item: an empty or partial config.toml in a run directory was read as all defaults (resume
// trained 100k iterations of acrobot; eval loaded the model into the wrong network).
TEST(CliErrors, AnEmptyOrPartialRecordedConfigIsRefusedByResumeAndEval) {
  TempDir dir("cdacn-clierr");
  const fs::path run_dir = dir.path() / "run";
  fs::create_directories(run_dir);
  std::ofstream(run_dir / "config.toml") << "";
  Result r = run({"train", "--resume", run_dir.string()}, dir, std::chrono::seconds(60));
  expect_one_error(r,
                   {"config " + (run_dir / "config.toml").string() +
                    " is empty (not a recorded run configuration)"},
                   "resume, empty");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(run_dir)) files.push_back(e.path().filename());
  EXPECT_EQ(files, std::vector<std::string>{"config.toml"}) << "nothing else is created";

  std::ofstream(run_dir / "model.pt") << "not read: the config is checked first";
  expect_one_error(run({"eval", "--run", run_dir.string(), "--steps", "5"}, dir),
                   {"is empty (not a recorded run configuration)"}, "eval, empty");

  std::ofstream(run_dir / "config.toml") << "[run]\nenv = \"pendulum\"\n";
  expect_one_error(
      run({"eval", "--run", run_dir.string(), "--steps", "5"}, dir),
      {"config " + (run_dir / "config.toml").string() + ": run.observation is missing"},
      "eval, partial");
  r = run({"train", "--resume", run_dir.string()}, dir, std::chrono::seconds(60));
  expect_one_error(r, {"run.observation is missing"}, "resume, partial");
}

// Item: OU noise with theta * dt > 2 validated and stopped the run mid-way.
TEST(CliErrors, UnstableOuNoiseIsRefusedBeforeTheRunDirectoryExists) {
  TempDir dir("cdacn-clierr");
  const std::string out = dir.file("out");
  const Result r = run({"train", "--preset", "pendulum-state", "--set", "agent.exploration=ou",
                        "--set", "agent.noise_sigma=10", "--set", "agent.ou_theta=10", "--set",
                        "agent.ou_dt=10", "--set", "run.iterations=3000", "--out", out},
                       dir);
  expect_one_error(r, {"agent.ou_theta * agent.ou_dt must be <= 2", "10 * 10 = 100"}, "ou");
  EXPECT_FALSE(fs::exists(out));
  expect_one_error(run({"train", "--set", "agent.replay_capacity=500", "--print-config"}, dir),
                   {"agent.warmup (1000) must be <= agent.replay_capacity (500)"}, "warm-up");
}

// Item: numbers beyond int64 / double were "not an integer" / "not a number".
TEST(CliErrors, NumbersBeyondTheirTypeAreOutOfRange) {
  TempDir dir("cdacn-clierr");
  expect_one_error(
      run({"train", "--set", "run.iterations=9223372036854775808", "--print-config"}, dir),
      {"'run.iterations': 9223372036854775808 is out of range (outside [1, 1000000000000])"},
      "--set int64 overflow");
  expect_one_error(run({"train", "--set", "agent.gamma=1e400", "--print-config"}, dir),
                   {"'agent.gamma': 1e400 is out of the range of a double"}, "--set double");
  const std::string actions = dir.write("a.csv", "0\n");
  expect_one_error(run({"rollout", "--env", "pendulum", "--set",
                        "max_episode_steps=99999999999999999999", "--actions", actions},
                       dir),
                   {"'max_episode_steps': 99999999999999999999 is out of range"}, "env --set");
}

// Item: a directory named metrics.csv was "empty" to `cdacn report`.
TEST(CliErrors, AMetricsFileThatIsADirectoryIsSaidToBeOne) {
  TempDir dir("cdacn-clierr");
  const fs::path csv = dir.path() / "grid/g/C-DACN-G/seed0/metrics.csv";
  fs::create_directories(csv);
  expect_one_error(run({"report", (dir.path() / "grid").string()}, dir),
                   {"'" + csv.string() + "' is a directory, not a metrics file"}, "report");
  EXPECT_FALSE(fs::exists(dir.path() / "grid/report"));
}

// Item: rollout printed null for a state or reward that overflowed.
TEST(CliErrors, ANonFiniteRolloutStepIsAnErrorNamingTheStep) {
  TempDir dir("cdacn-clierr");
  const std::string actions = dir.write("a.csv", "0\n0\n0\n");
  // theta_dot = 1e200: the first reward, -(... + 0.1 theta_dot^2), is -inf.
  expect_one_error(
      run({"rollout", "--env", "pendulum", "--state", "0,1e200", "--actions", actions}, dir),
      {"step 1: the reward became non-finite (reward = -inf)"}, "pendulum");
  // dtheta1 = 1e300: the acrobot's RK4 step overflows to NaN.
  expect_one_error(
      run({"rollout", "--env", "acrobot", "--state", "0,0,1e300,0", "--actions", actions}, dir),
      {"step 1: the state and the reward became non-finite (theta1 = "}, "acrobot");
}

// Item: an allocation failure inside LibTorch printed "unexpected failure" and a backtrace of
// a few kilobytes. A 17 GB weight matrix under a 4 GB address-space limit fails to allocate
// on any machine.
TEST(CliErrors, ALibTorchAllocationFailureIsOneShortOutOfMemoryLine) {
  TempDir dir("cdacn-clierr");
  const std::string cmd = std::string("ulimit -v 4000000 && exec '") + CDACN_BINARY +
                          "' bench --only act --observation state --set agent.features=65536 "
                          "--set agent.head_hidden=65536 --repeats 1";
  const Result r = run_argv({"/bin/sh", "-c", cmd}, dir);
  EXPECT_EQ(r.status, 2) << describe(r);
  const auto lines = lines_of(r.err);
  ASSERT_EQ(lines.size(), 1u) << describe(r);
  EXPECT_EQ(lines[0].rfind("cdacn: error: out of memory (DefaultCPUAllocator", 0), 0u) << r.err;
  EXPECT_EQ(r.err.find("frame #"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("unexpected failure"), std::string::npos) << r.err;
  EXPECT_LT(r.err.size(), 400u) << r.err;
}

// Item: `cdacn demo` into a folder it cannot write to gave one error per environment, exit 1.
// As root a chmod does not stop writes: the folder is made immutable (chattr +i) or a
// read-only tmpfs is mounted on it; the test is skipped if neither can be done.
TEST(CliErrors, ADemoIntoAReadOnlyFolderIsOneErrorAndWritesNothing) {
  TempDir dir("cdacn-clierr");
  const fs::path ro = dir.path() / "ro";
  fs::create_directories(ro);
  std::string undo;
  if (std::system(("chattr +i '" + ro.string() + "' 2>/dev/null").c_str()) == 0) {
    undo = "chattr -i '" + ro.string() + "'";
  } else if (mount("tmpfs", ro.c_str(), "tmpfs", MS_RDONLY, "size=1M") == 0) {
    undo = "umount '" + ro.string() + "'";
  } else {
    GTEST_SKIP() << "cannot make a read-only folder here (no chattr +i, no tmpfs mount)";
  }
  struct Undo {
    std::string cmd;
    ~Undo() { (void)std::system(cmd.c_str()); }
  } guard{undo};
  // Not writable even to root: otherwise this test would prove nothing.
  ASSERT_NE(access(ro.c_str(), W_OK), 0);

  Result r = run({"demo", "--out", ro.string(), "--steps", "2"}, dir);
  expect_one_error(r, {"cannot write to the output directory '" + ro.string() + "'"}, "demo");
  EXPECT_TRUE(fs::is_empty(ro));
  r = run({"demo", "--out", (ro / "sub").string(), "--steps", "2"}, dir);
  expect_one_error(r, {"cannot create the output directory '" + (ro / "sub").string() + "'"},
                   "demo, a folder inside");
}

// Item: run.threads = 256 on a 2-core machine crawled. The threads used are capped at the
// cores, with a note; the bench's header says how many it used.
TEST(CliErrors, MoreThreadsThanCoresAreCappedWithANote) {
  TempDir dir("cdacn-clierr");
  const unsigned cores = std::thread::hardware_concurrency();
  const Result r =
      run({"bench", "--only", "replay", "--observation", "state", "--threads", "256"}, dir);
  ASSERT_EQ(r.status, 0) << describe(r);
  const unsigned used = cores == 0 ? 256 : std::min(256u, cores);
  EXPECT_NE(r.out.find(", " + std::to_string(used) + " thread(s);"), std::string::npos) << r.out;
  if (used < 256) {
    EXPECT_EQ(r.err, "cdacn: note: run.threads = 256 is more than the " + std::to_string(cores) +
                         " cores of this machine; using " + std::to_string(cores) + " threads\n");
  }
}

// Item: bench options that could only fail at the end (--json into a missing folder, a
// batch larger than the synthetic replay) are errors before the bench prints anything.
TEST(CliErrors, BenchOptionsAreCheckedBeforeTheBenchRuns) {
  TempDir dir("cdacn-clierr");
  expect_one_error(run({"bench", "--only", "replay", "--json", dir.file("no/such/b.json")}, dir),
                   {"--json: folder '" + dir.file("no/such") + "'", "does not exist"},
                   "json folder");
  fs::create_directories(dir.file("jdir"));
  expect_one_error(run({"bench", "--only", "replay", "--json", dir.file("jdir")}, dir),
                   {"--json: '" + dir.file("jdir") + "' is a directory"}, "json directory");
  expect_one_error(
      run({"bench", "--only", "learner", "--observation", "state", "--set", "agent.batch_size=6000",
           "--set", "agent.warmup=6000", "--set", "agent.replay_capacity=10000"},
          dir),
      {"agent.batch_size = 6000 is more than the learner bench's synthetic replay"}, "batch");
}
