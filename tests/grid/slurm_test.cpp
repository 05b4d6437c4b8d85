// `cdacn grid --backend slurm`, `grid status` and `grid cancel` (docs/cluster.md): the batch
// script and its parts by hand, the errors that need no cluster, and, on a real one-node
// cluster that scripts/slurm-local.sh starts (root only; the tests say why they skip
// otherwise), grids whose results equal the local backend's byte for byte: straight through,
// across jobs cut by a time limit, after a requeue (what preemption does), and after cancel.
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <future>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>

#include "core/error.hpp"
#include "core/run_lock.hpp"
#include "core/subprocess.hpp"
#include "grid/slurm_script.hpp"
#include "test_util.hpp"
#include "train/presets.hpp"
#include "train/train_config.hpp"

namespace cdacn {
namespace {

namespace fs = std::filesystem;
using testing::read_file;
using testing::run_process;
using testing::TempDir;

TEST(Subprocess, CollectsOutputErrorAndExitCode) {
  const auto r = run_program({"sh", "-c", "echo out; echo err >&2; exit 3"});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_EQ(r.out, "out\n");
  EXPECT_EQ(r.err, "err\n");
  EXPECT_FALSE(r.timed_out);
  const auto slow = run_program({"sleep", "5"}, 0.2);
  EXPECT_TRUE(slow.timed_out);
  EXPECT_EQ(slow.exit_code, 128 + 9);
  EXPECT_TRUE(find_on_path("sh").has_value());
  EXPECT_FALSE(find_on_path("no-such-program-cdacn").has_value());
  EXPECT_NE(
      testing::error_of([] { run_program({"no-such-program-cdacn"}); }).find("not found on PATH"),
      std::string::npos);
}

// What the bench's reference (2>&1, no time limit) and the report's gnuplot (its own
// directory, stdout discarded, a signal told apart from an exit status) ask of it.
TEST(Subprocess, OptionsMergeDiscardRunElsewhereAndNameTheSignal) {
  TempDir t;
  ProgramOptions merged;
  merged.merge_error = true;
  merged.timeout_seconds = 0;  // no limit
  auto r = run_program({"sh", "-c", "echo out; echo err >&2; echo last"}, merged);
  EXPECT_EQ(r.out, "out\nerr\nlast\n");
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(r.exit_code, 0);
  ProgramOptions quiet;
  quiet.capture_output = false;
  quiet.directory = t.path();
  r = run_program({"sh", "-c", "pwd; pwd >&2; exit 4"}, quiet);
  EXPECT_EQ(r.out, "");
  EXPECT_EQ(r.err, fs::canonical(t.path()).string() + "\n");
  EXPECT_EQ(r.exit_code, 4);
  EXPECT_EQ(r.signal, 0);
  r = run_program({"sh", "-c", "kill -TERM $$"});
  EXPECT_EQ(r.signal, SIGTERM);
  EXPECT_EQ(r.exit_code, 128 + SIGTERM);
  // A program that closes its output and goes on is still killed at the limit.
  const auto start = std::chrono::steady_clock::now();
  r = run_program({"sh", "-c", "exec >/dev/null 2>&1; sleep 5"}, 0.3);
  EXPECT_TRUE(r.timed_out);
  EXPECT_EQ(r.signal, SIGKILL);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(3));
}

TEST(SlurmTime, EveryFormatSlurmTakes) {
  EXPECT_EQ(grid::slurm_time_seconds("1"), 60);
  EXPECT_EQ(grid::slurm_time_seconds("90"), 5400);
  EXPECT_EQ(grid::slurm_time_seconds("1:30"), 90);
  EXPECT_EQ(grid::slurm_time_seconds("01:00:00"), 3600);
  EXPECT_EQ(grid::slurm_time_seconds("2-0"), 2 * 86400);
  EXPECT_EQ(grid::slurm_time_seconds("1-2:3"), 86400 + 2 * 3600 + 3 * 60);
  EXPECT_EQ(grid::slurm_time_seconds("1-2:3:4"), 86400 + 2 * 3600 + 3 * 60 + 4);
  for (const char* bad : {"", "x", "0", "0:0", "1:2:3:4", "-1", "1-", "infinite", "1.5", "1:x"})
    EXPECT_THROW(grid::slurm_time_seconds(bad), Error) << bad;
  EXPECT_NE(testing::error_of([] { grid::slurm_time_seconds("soon"); }).find("'soon'"),
            std::string::npos);
}

TEST(SlurmTime, TheSignalComesTwoMinutesOrHalfTheLimitBefore) {
  EXPECT_EQ(grid::signal_lead_seconds(3600), 120);
  EXPECT_EQ(grid::signal_lead_seconds(240), 120);
  EXPECT_EQ(grid::signal_lead_seconds(239), 119);
  EXPECT_EQ(grid::signal_lead_seconds(60), 30);
}

TEST(SlurmScript, OneTaskPerRunWithTheRunsResourcesAndOptions) {
  grid::SlurmOptions o;
  o.partition = "gpu";
  o.time = "4:00:00";
  o.account = "lab";
  o.qos = "long";
  o.sbatch_args = {"--exclusive"};
  const std::string s = grid::slurm_batch_script({"/g/a/seed0", "/g/it's/seed1"}, "/bin/cdacn",
                                                 "/g/.slurm/array-0.sh", "/g/.slurm", 2, 1865, o);
  for (const char* line :
       {"#SBATCH --array=0-1\n", "#SBATCH --cpus-per-task=2\n", "#SBATCH --mem=1865M\n",
        "#SBATCH --requeue\n", "#SBATCH --signal=B:USR1@120\n", "#SBATCH --partition=gpu\n",
        "#SBATCH --time=4:00:00\n", "#SBATCH --account=lab\n", "#SBATCH --qos=long\n",
        "#SBATCH --exclusive\n", "#SBATCH --output=/g/.slurm/%A_%a.out\n",
        "#SBATCH --comment=/g/.slurm/array-0.sh\n", "  '/g/it'\\''s/seed1'\n",
        "exe='/bin/cdacn'\n"})
    EXPECT_NE(s.find(line), std::string::npos) << line;
  EXPECT_EQ(s.find("--partition", s.find("--qos")), std::string::npos);  // each once
  EXPECT_THROW(grid::slurm_batch_script({}, "/bin/cdacn", "/s", "/o", 1, 1, o), Error);
}

// The traps are the script's first commands (after `set -u` and the flags they set): a USR1 or
// TERM before the run starts is recorded, never bash's default end of the job. Their
// behaviour is tested on the real cluster below (ATimeLimitSignalBeforeTheFirstCheckpoint...,
// the stop and cancel tests).
TEST(SlurmScript, TheTrapsComeBeforeAnyOtherCommand) {
  const std::string s = grid::slurm_batch_script({"/g/a/seed0"}, "/bin/cdacn", "/g/.slurm/a.sh",
                                                 "/g/.slurm", 1, 100, grid::SlurmOptions{});
  std::istringstream in(s);
  std::vector<std::string> commands;
  for (std::string line; std::getline(in, line);)
    if (!line.empty() && line[0] != '#') commands.push_back(line);
  ASSERT_GE(commands.size(), 6u);
  EXPECT_EQ(commands[0], "set -u");
  EXPECT_EQ(commands[1], "child=");
  EXPECT_EQ(commands[2], "limit=0");
  EXPECT_EQ(commands[3], "stop=0");
  EXPECT_EQ(commands[4].rfind("trap 'limit=1; stop=1;", 0), 0u) << commands[4];
  EXPECT_EQ(commands[4].substr(commands[4].size() - 5), " USR1");
  EXPECT_EQ(commands[5].rfind("trap 'stop=1;", 0), 0u) << commands[5];
  EXPECT_EQ(commands[5].substr(commands[5].size() - 5), " TERM");
  // Each once: the task's part does not set them again (which would forget an early signal).
  EXPECT_EQ(s.find("stop=0", s.find("stop=0") + 1), std::string::npos);
  EXPECT_EQ(s.find("trap '", s.find(" TERM\n") + 1), std::string::npos);
}

TEST(SlurmScript, AGridPathTheDirectivesCannotCarryIsRefused) {
  EXPECT_NO_THROW(grid::require_slurm_path("/shared/me/grid-1/acrobot_v2.x"));
  for (const std::string& bad : std::vector<std::string>{"/tmp/my grid", "/tmp/it's", "/tmp/a\"b",
                                                         "/tmp/a\\b", "/tmp/a\tb", "/tmp/a\nb"}) {
    const std::string msg = testing::error_of([&] { grid::require_slurm_path(bad); });
    EXPECT_NE(msg.find("#SBATCH lines cannot carry"), std::string::npos) << bad;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  EXPECT_NE(testing::error_of([] { grid::require_slurm_path("/tmp/a\nb"); }).find("'/tmp/a\\nb'"),
            std::string::npos);
}

TEST(SlurmScript, MemoryIsTheReplayAndAQuarterPlusOneGigabyte) {
  // 100,000 frames of 84 x 84 bytes = 705.6 MB, + 1/4 = 882,000,000 B = 841 MB, + 1024.
  EXPECT_EQ(grid::run_memory_mb(train::preset("acrobot-pixels")), 841 + 1024);
  // From state: 100,000 x 6 floats = 2.4 MB, + 1/4 = 3,000,000 B = 2 MB, + 1024.
  EXPECT_EQ(grid::run_memory_mb(train::preset("acrobot-state")), 2 + 1024);
}

TEST(SlurmRecord, TheLastJobOfARunIsItsJob) {
  TempDir t;
  const std::string path =
      t.write("jobs", grid::job_record_line("5_0", "/g/a") + grid::job_record_line("5_1", "/g/b") +
                          grid::job_record_line("9_0", "/g/a"));
  const auto jobs = grid::read_job_record(path);
  EXPECT_EQ(jobs.at("/g/a"), "9_0");
  EXPECT_EQ(jobs.at("/g/b"), "5_1");
  EXPECT_TRUE(grid::read_job_record(t.file("none")).empty());
  t.write("bad", "5_0 /g/a\n");
  EXPECT_NE(testing::error_of([&] { grid::read_job_record(t.file("bad")); }).find("bad:1"),
            std::string::npos);
  const auto q = grid::parse_squeue("5_0|RUNNING\n5_1|PENDING\n\n");
  EXPECT_EQ(q.at("5_0"), "RUNNING");
  EXPECT_EQ(q.at("5_1"), "PENDING");
  EXPECT_EQ(q.size(), 2u);
  const auto listed =
      grid::parse_squeue_jobs("5_0|RUNNING|/g/.slurm/array-0.sh\n9|PENDING|(null)\n\n");
  ASSERT_EQ(listed.size(), 2u);
  EXPECT_EQ(listed[0].id, "5_0");
  EXPECT_EQ(listed[0].state, "RUNNING");
  EXPECT_EQ(listed[0].comment, "/g/.slurm/array-0.sh");
  EXPECT_EQ(listed[1].comment, "(null)");
  EXPECT_EQ(grid::array_index("17_3"), 3u);
  EXPECT_EQ(grid::array_index("17_120"), 120u);
  for (const char* id : {"17", "17_", "_x", "17_3x", "17_-1"})
    EXPECT_EQ(grid::array_index(id), std::nullopt) << id;
  EXPECT_EQ(grid::runs_file_of("/g/.slurm/array-0.sh"), "/g/.slurm/array-0.sh.runs");
}

// The grid's state-run options shared by the tests: S and G on acrobot from state, one thread.
std::vector<std::string> grid_args(const std::string& out, const std::string& iterations,
                                   const std::string& rules = "S,G",
                                   const std::string& seeds = "2") {
  return {CDACN_BINARY,    "grid",
          "--out",         out,
          "--envs",        "acrobot",
          "--observation", "state",
          "--rules",       rules,
          "--arch",        "consolidated",
          "--seeds",       seeds,
          "--set",         "run.iterations=" + iterations,
          "--set",         "run.eval_every=2000",
          "--set",         "run.eval_steps=200",
          "--set",         "run.threads=1"};
}

std::vector<std::string> with(std::vector<std::string> args, std::vector<std::string> more) {
  args.insert(args.end(), more.begin(), more.end());
  return args;
}

TEST(SlurmCli, BadInputIsOneLineAndWritesNothing) {
  TempDir t;
  const std::string g = t.file("grid");
  struct Case {
    std::vector<std::string> extra;
    std::vector<std::string> env;
    const char* message;
  };
  const std::vector<Case> cases = {
      {{"--backend", "pbs"}, {}, "unknown backend 'pbs'"},
      {{"--partition", "x"}, {}, "need --backend slurm"},
      {{"--backend", "slurm", "--cpus", "2"}, {}, "--cpus is the local backend's"},
      {{"--backend", "slurm", "--time", "soon"}, {}, "not a Slurm time limit"},
      {{"--backend", "slurm"}, {"PATH=/nonexistent"}, "no sbatch on PATH"},
  };
  for (const auto& c : cases) {
    const auto r = run_process(with(grid_args(g, "3000"), c.extra), t.path(), c.env);
    EXPECT_EQ(r.status, 2) << c.message;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
    EXPECT_EQ(testing::lines_of(r.err).size(), 1u) << r.err;
    EXPECT_FALSE(fs::exists(g)) << c.message;
  }
  const auto s = run_process({CDACN_BINARY, "grid", "status", t.file("none")}, t.path());
  EXPECT_EQ(s.status, 2);
  EXPECT_NE(s.err.find("does not exist"), std::string::npos) << s.err;
  fs::create_directories(t.file("plain"));
  const auto c = run_process({CDACN_BINARY, "grid", "cancel", t.file("plain")}, t.path());
  EXPECT_EQ(c.status, 2);
  EXPECT_NE(c.err.find("not a grid directory"), std::string::npos) << c.err;
}

// --- On a real cluster ---------------------------------------------------------------------

class SlurmCluster : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (geteuid() != 0) {
      skip_reason_ = "a local Slurm cluster needs root (scripts/slurm-local.sh starts daemons)";
      return;
    }
    TempDir t;
    const auto r =
        run_process({"/bin/bash", std::string(CDACN_SOURCE_DIR) + "/scripts/slurm-local.sh"},
                    t.path(), {}, std::chrono::seconds(300));
    ready_ = r.status == 0 && r.out.find("ready") != std::string::npos;
    if (!ready_) start_error_ = r.out + r.err;
  }
  void SetUp() override {
    if (!skip_reason_.empty()) GTEST_SKIP() << skip_reason_;
    ASSERT_TRUE(ready_) << "scripts/slurm-local.sh did not start the cluster: " << start_error_;
  }

  static std::string status_of(const std::string& grid) {
    return run_process({CDACN_BINARY, "grid", "status", grid}, fs::path(grid).parent_path()).out;
  }
  // Waits until `grid status` says `want` (a substring of its totals line), up to `limit`;
  // false at once when a run failed or is damaged and `want` is not that (a crashed task is
  // not waited for until the limit).
  static bool wait_for(const std::string& grid, const std::string& want,
                       std::chrono::seconds limit = std::chrono::seconds(600)) {
    const auto until = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < until) {
      const auto lines = testing::lines_of(status_of(grid));
      if (!lines.empty() && lines.back().find(want) != std::string::npos) return true;
      for (const char* bad : {" failed", " damaged"})
        if (!lines.empty() && lines.back().find(bad) != std::string::npos &&
            want.find(bad + 1) == std::string::npos)
          return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    return false;
  }
  // Submits the one-run grid `g` of rule `rule` (20000 iterations) whose run waits at iteration
  // 4000 (CDACN_PAUSE_AT; sbatch passes the environment on) until a signal comes; whether the
  // run got there within two minutes.
  static bool submit_paused_at_4000(const TempDir& t, const std::string& g, const char* rule,
                                    const std::string& marker_name = "paused") {
    const std::string marker = t.file(marker_name);
    if (run_process(with(grid_args(g, "20000", rule, "1"), {"--backend", "slurm"}), t.path(),
                    {"CDACN_PAUSE_AT=4000:" + marker})
            .status != 0)
      return false;
    for (int i = 0; i < 1200 && !fs::exists(marker); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    return fs::exists(marker);
  }
  static std::string squeue() {
    TempDir t;
    return run_process({"/usr/bin/squeue", "-h", "-r", "-o", "%i|%T"}, t.path()).out;
  }
  // The same logs, byte for byte, for every run of both grids.
  static void expect_same_runs(const std::string& a, const std::string& b, int runs) {
    int compared = 0;
    for (const auto& e : fs::recursive_directory_iterator(a)) {
      const std::string name = e.path().filename().string();
      if (name != "metrics.csv" && name != "episodes.csv") continue;
      const fs::path other = fs::path(b) / fs::relative(e.path(), a);
      EXPECT_EQ(read_file(e.path()), read_file(other)) << other;
      ++compared;
    }
    EXPECT_EQ(compared, 2 * runs);
  }

  // The local backend's grid into `dir`, on a thread of its own (it runs beside the cluster's).
  static std::future<int> local_grid(std::vector<std::string> args, const fs::path& cwd) {
    return std::async(std::launch::async,
                      [args = std::move(args), cwd] { return run_process(args, cwd).status; });
  }

  static inline bool ready_ = false;
  static inline std::string skip_reason_, start_error_;
};

TEST_F(SlurmCluster, ASubmittedGridEqualsTheLocalOne) {
  TempDir t;
  const std::string g = t.file("slurm"), local = t.file("local");
  const auto sub = run_process(with(grid_args(g, "3000"), {"--backend", "slurm"}), t.path());
  ASSERT_EQ(sub.status, 0) << sub.err;
  EXPECT_NE(sub.err.find("submitted 4 run(s) as Slurm job"), std::string::npos) << sub.err;
  EXPECT_NE(sub.err.find("under /tmp"), std::string::npos);  // the shared-filesystem warning
  auto reference = local_grid(grid_args(local, "3000"), t.path());
  ASSERT_TRUE(wait_for(g, "4 finished")) << status_of(g);
  ASSERT_EQ(reference.get(), 0);
  expect_same_runs(local, g, 4);
  // The task's output went to the run's own log, as under the local backend.
  EXPECT_NE(read_file(g + "/acrobot-state/C-DACN-S/seed0.log").find("cdacn train: done"),
            std::string::npos);
  const auto again = run_process(with(grid_args(g, "3000"), {"--backend", "slurm"}), t.path());
  EXPECT_NE(again.err.find("0 submitted, 0 already queued or running, 4 finished"),
            std::string::npos)
      << again.err;
}

// A state grid over acrobot and bounce is two arrays (their replay memories differ). When sbatch
// takes the first and refuses the second, the first stays queued and recorded (job record,
// script, seed configs, .grid-runs), and nothing of the second is left.
TEST_F(SlurmCluster, ASecondArrayRefusedKeepsTheFirstQueuedAndRecorded) {
  TempDir t;
  const std::string g = t.file("slurm");
  fs::create_directories(t.file("bin"));
  const std::string fake =
      t.write("bin/sbatch",
              "#!/bin/sh\n"
              "n=$(cat \"$CDACN_SBATCH_COUNT\" 2>/dev/null || echo 0)\n"
              "echo $((n + 1)) > \"$CDACN_SBATCH_COUNT\"\n"
              "if [ \"$n\" -ge 1 ]; then\n"
              "  echo 'sbatch: error: Batch job submission failed: injected' >&2\n"
              "  exit 1\n"
              "fi\n"
              "exec /usr/bin/sbatch \"$@\"\n");
  fs::permissions(fake, fs::perms::owner_all);
  std::vector<std::string> args = grid_args(g, "100000");
  for (std::size_t i = 0; i + 1 < args.size(); ++i)
    if (args[i] == "--envs") args[i + 1] = "acrobot,bounce";
  const auto r = run_process(with(args, {"--backend", "slurm"}), t.path(),
                             {"PATH=" + t.file("bin") + ":" + std::getenv("PATH"),
                              "CDACN_SBATCH_COUNT=" + t.file("count")});
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("sbatch refused the job: sbatch: error: Batch job submission failed: "
                       "injected"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(testing::lines_of(read_file(g + "/.slurm/jobs")).size(), 4u);  // acrobot's 4 runs
  EXPECT_TRUE(fs::exists(g + "/.slurm/array-0.sh"));
  EXPECT_FALSE(fs::exists(g + "/.slurm/array-1.sh"));
  const auto recorded = testing::lines_of(read_file(g + "/.grid-runs"));
  EXPECT_EQ(recorded.size(), 4u);
  for (const auto& run : recorded) {
    EXPECT_EQ(run.rfind("acrobot-state/", 0), 0u) << run;
    EXPECT_TRUE(fs::exists(g + "/" + run + ".toml")) << run;
  }
  EXPECT_FALSE(fs::exists(g + "/bounce-state/C-DACN-S/seed0.toml"));
  EXPECT_NE(status_of(g).find("4 runs:"), std::string::npos) << status_of(g);
  // A task's record line can be lost (a resubmitted task records its new job with a printf
  // after its sbatch): status and cancel still find each job by its array script and index.
  fs::remove(g + "/.slurm/jobs");
  const std::string found = status_of(g);
  EXPECT_EQ(found.find("not started"), std::string::npos) << found;
  EXPECT_NE(found.find("(Slurm job"), std::string::npos) << found;
  const auto cancel = run_process({CDACN_BINARY, "grid", "cancel", g}, t.path());
  EXPECT_EQ(cancel.status, 0) << cancel.err;
  EXPECT_NE(cancel.err.find("cancelled 4 Slurm job(s)"), std::string::npos) << cancel.err;
  for (int i = 0; i < 600 && !squeue().empty(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(squeue(), "");
}

TEST_F(SlurmCluster, OptionsSlurmRefusesAreOneLineAndLeaveNothing) {
  TempDir t;
  const std::string g = t.file("slurm");
  const auto r = run_process(
      with(grid_args(g, "3000"), {"--backend", "slurm", "--sbatch-arg", "--no-such-sbatch-option"}),
      t.path());
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("sbatch refused the job: "), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(g));
  const auto p = run_process(
      with(grid_args(g, "3000"), {"--backend", "slurm", "--partition", "no-such-partition"}),
      t.path());
  EXPECT_EQ(p.status, 2);
  EXPECT_NE(p.err.find("sbatch refused the job: "), std::string::npos) << p.err;
  EXPECT_NE(p.err.find("artition"), std::string::npos) << p.err;
  EXPECT_FALSE(fs::exists(g));
}

TEST_F(SlurmCluster, ARunLongerThanTheTimeLimitGoesOnInNewJobsWithTheSameResult) {
  TempDir t;
  const std::string g = t.file("slurm"), local = t.file("local");
  // The limit is one minute and its signal comes 30 s before it. The run waits at iteration
  // 4000 (CDACN_PAUSE_AT, up to two minutes) until a signal comes, so the first job is cut by
  // the time limit however fast the machine trains; the resumed job goes on from the checkpoint
  // at 4000 without waiting again. (A run merely long enough is not: the fused learner made
  // 60k iterations take under 30 s.)
  const auto args = grid_args(g, "20000", "S", "1");
  ASSERT_EQ(run_process(with(args, {"--backend", "slurm", "--time", "1"}), t.path(),
                        {"CDACN_PAUSE_AT=4000:" + t.file("paused")})
                .status,
            0);
  auto reference = local_grid(grid_args(local, "20000", "S", "1"), t.path());
  // Shorter than ctest's 900 s (the cluster's start is in it too), so that a run that never
  // finishes fails here with its status and log, not as a timeout that prints nothing.
  ASSERT_TRUE(wait_for(g, "1 finished", std::chrono::seconds(480)))
      << status_of(g) << read_file(g + "/acrobot-state/C-DACN-S/seed0.log");
  ASSERT_EQ(reference.get(), 0);
  expect_same_runs(local, g, 1);
  const auto jobs = testing::lines_of(read_file(g + "/.slurm/jobs"));
  EXPECT_GE(jobs.size(), 2u) << "the run should have needed more than one job";
  EXPECT_NE(read_file(g + "/acrobot-state/C-DACN-S/seed0.log").find("checkpoint written"),
            std::string::npos);
}

// Slurm may send the time limit's signal up to a minute earlier than asked (sbatch(1),
// --signal), so it can reach a run before its first checkpoint: as the task or `cdacn train`
// starts, or in the untrained policy's evaluation, where a stop keeps nothing. The task then
// starts the run again in a new job, instead of leaving it stopped and the grid unfinished
// (which made the test above hang about once in 25 runs: its signal came in the job's first
// second). Here the signal is sent by hand, as --signal=B:USR1 sends it (to the batch shell), to
// `n` jobs in turn (from the run's current job), each once its `cdacn train` holds the run (it
// has its stop handler then) and so is in the untrained evaluation (about 3 s: 40,000 steps).
bool send_the_limit_signal_before_the_first_checkpoint(const std::string& g, int n) {
  const std::string run = g + "/acrobot-state/C-DACN-S/seed0";
  const auto restarts = [&] {
    const std::string text = fs::exists(run + ".log") ? read_file(run + ".log") : "";
    int found = 0;
    for (auto at = text.find(grid::kEarlySignal); at != std::string::npos;
         at = text.find(grid::kEarlySignal, at + 1))
      ++found;
    return found;
  };
  const int before = restarts();
  for (int sent = 0; sent < n; ++sent) {
    // The job before has ended (its task wrote the restart line after its run exited).
    bool ready = false;
    for (int i = 0; i < 2400 && !ready; ++i) {
      ready = restarts() == before + sent && fs::exists(run) && RunLock::holder(run).has_value();
      if (!ready) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (!ready) return false;
    const std::string last = testing::lines_of(read_file(g + "/.slurm/jobs")).back();
    TempDir t;
    if (run_process(
            {"/usr/bin/scancel", "--batch", "--signal=USR1", last.substr(0, last.find('\t'))},
            t.path())
            .status != 0)
      return false;
  }
  return true;
}

TEST_F(SlurmCluster, ATimeLimitSignalBeforeTheFirstCheckpointStartsTheRunAgainInANewJob) {
  TempDir t;
  const std::string g = t.file("slurm"), local = t.file("local");
  // 40,000 greedy steps: an untrained evaluation of about 3 s, in which the signal comes.
  const auto args = with(grid_args(g, "2000", "S", "1"), {"--set", "run.eval_steps=40000"});
  ASSERT_EQ(run_process(with(args, {"--backend", "slurm", "--time", "30"}), t.path()).status, 0);
  ASSERT_TRUE(send_the_limit_signal_before_the_first_checkpoint(g, 1)) << status_of(g);
  auto reference = local_grid(
      with(grid_args(local, "2000", "S", "1"), {"--set", "run.eval_steps=40000"}), t.path());
  ASSERT_TRUE(wait_for(g, "1 finished", std::chrono::seconds(300))) << status_of(g);
  ASSERT_EQ(reference.get(), 0);
  expect_same_runs(local, g, 1);
  const auto jobs = testing::lines_of(read_file(g + "/.slurm/jobs"));
  ASSERT_EQ(jobs.size(), 2u);
  const std::string log = read_file(g + "/acrobot-state/C-DACN-S/seed0.log");
  EXPECT_NE(log.find("stopped during the untrained policy's evaluation"), std::string::npos) << log;
  const std::string second = jobs[1].substr(0, jobs[1].find('\t'));
  EXPECT_NE(log.find("cdacn grid: the time limit's signal came before the run's first "
                     "checkpoint (restart 1 of 2); it starts again in job " +
                     second + "\n"),
            std::string::npos)
      << log;
}

// The third time the signal comes before a checkpoint, the limit is too short for the run to
// start: the run fails, saying so, instead of being submitted again and again.
TEST_F(SlurmCluster, ARunTheLimitSignalReachesBeforeACheckpointThreeTimesFails) {
  TempDir t;
  const std::string g = t.file("slurm");
  const auto args = with(grid_args(g, "2000", "S", "1"), {"--set", "run.eval_steps=40000"});
  ASSERT_EQ(run_process(with(args, {"--backend", "slurm", "--time", "30"}), t.path()).status, 0);
  ASSERT_TRUE(send_the_limit_signal_before_the_first_checkpoint(g, 3)) << status_of(g);
  ASSERT_TRUE(wait_for(g, "1 failed", std::chrono::seconds(120))) << status_of(g);
  const std::string said =
      "cdacn grid: FAILED: the time limit's signal came 3 times before the run's first "
      "checkpoint; give its jobs a longer --time";
  const std::string run = g + "/acrobot-state/C-DACN-S/seed0";
  EXPECT_NE(status_of(g).find(run + "  failed: " + said), std::string::npos) << status_of(g);
  EXPECT_EQ(testing::lines_of(read_file(run + ".log")).back(), said);
  EXPECT_EQ(testing::lines_of(read_file(g + "/.slurm/jobs")).size(), 3u);
  for (int i = 0; i < 100 && !squeue().empty(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(squeue(), "");
  // Submitted again (a longer --time, say), the run counts afresh: one more early signal starts
  // it again instead of failing it at once.
  ASSERT_EQ(run_process(with(args, {"--backend", "slurm", "--time", "30"}), t.path()).status, 0);
  ASSERT_TRUE(send_the_limit_signal_before_the_first_checkpoint(g, 1)) << status_of(g);
  ASSERT_TRUE(wait_for(g, "1 finished", std::chrono::seconds(300))) << status_of(g);
  EXPECT_NE(read_file(run + ".log")
                .find(std::string(grid::kEarlySignal) + " (restart 1 of 2)",
                      read_file(run + ".log").find(said)),
            std::string::npos)
      << read_file(run + ".log");
}

// A task whose `cdacn train` crashes (here SIGABRT, sent while it waits at iteration 4000) ends
// its job with the crash written in the run's log, so `grid status` says failed, not stopped;
// one stopped by a SIGTERM of its own stays stopped.
TEST_F(SlurmCluster, ACrashedTaskIsFailedInStatusAndAStoppedOneIsNot) {
  TempDir t;
  const std::string g = t.file("slurm");
  ASSERT_TRUE(submit_paused_at_4000(t, g, "S")) << status_of(g);
  const std::string run = g + "/acrobot-state/C-DACN-S/seed0";
  const auto child = RunLock::holder(run);
  ASSERT_TRUE(child.has_value());
  ASSERT_EQ(kill(*child, SIGABRT), 0);
  ASSERT_TRUE(wait_for(g, "1 failed", std::chrono::seconds(120))) << status_of(g);
  const std::string said = "cdacn grid: FAILED: cdacn train was killed by signal 6 (SIGABRT)";
  EXPECT_NE(status_of(g).find(run + "  failed: " + said), std::string::npos) << status_of(g);
  EXPECT_EQ(testing::lines_of(read_file(run + ".log")).back(), said);
  EXPECT_NE(read_file(run + ".log")
                .find("cdacn train: crashed with SIGABRT (signal 6) after "
                      "iteration 4000; the stack follows\n"),
            std::string::npos)
      << read_file(run + ".log");

  // A SIGTERM sent to `cdacn train` itself, not through Slurm, is a stop (its exit 143 after
  // the checkpoint), not a crash: stopped and resumable.
  const std::string g2 = t.file("slurm-term");
  ASSERT_TRUE(submit_paused_at_4000(t, g2, "S", "paused-term")) << status_of(g2);
  const std::string run2 = g2 + "/acrobot-state/C-DACN-S/seed0";
  const auto child2 = RunLock::holder(run2);
  ASSERT_TRUE(child2.has_value());
  ASSERT_EQ(kill(*child2, SIGTERM), 0);
  ASSERT_TRUE(wait_for(g2, "1 stopped", std::chrono::seconds(120))) << status_of(g2);
  EXPECT_NE(status_of(g2).find(run2 + "  stopped at iteration 4000 (its checkpoint"),
            std::string::npos)
      << status_of(g2);
  EXPECT_EQ(read_file(run2 + ".log").find("FAILED"), std::string::npos) << read_file(run2 + ".log");
}

TEST_F(SlurmCluster, ARequeuedTaskGivesTheSameResult) {
  TempDir t;
  const std::string g = t.file("slurm"), local = t.file("local");
  // The run waits at iteration 4000 (CDACN_PAUSE_AT, docs/training.md) until a signal comes:
  // the requeue below.
  ASSERT_TRUE(submit_paused_at_4000(t, g, "G")) << status_of(g);
  EXPECT_NE(status_of(g).find("running (Slurm job"), std::string::npos) << status_of(g);
  const std::string log = g + "/acrobot-state/C-DACN-G/seed0.log";
  const std::string last = testing::lines_of(read_file(g + "/.slurm/jobs")).back();
  const std::string job = last.substr(0, last.find('\t'));
  ASSERT_EQ(run_process({"/usr/bin/scontrol", "requeue", job}, t.path()).status, 0);
  // Slurm holds a requeued job about two minutes (EligibleTime = requeue + 121 s), then the
  // task starts again and resumes from the checkpoint the SIGTERM made.
  auto reference = local_grid(grid_args(local, "20000", "G", "1"), t.path());
  ASSERT_TRUE(wait_for(g, "1 finished", std::chrono::seconds(600))) << status_of(g);
  ASSERT_EQ(reference.get(), 0);
  expect_same_runs(local, g, 1);
  EXPECT_NE(read_file(log).find("stopped at iteration 4000; checkpoint written"), std::string::npos)
      << read_file(log);
}

TEST_F(SlurmCluster, StatusShowsQueuedAndRunningResubmittingAddsNoJobAndCancelLeavesCheckpoints) {
  TempDir t;
  const std::string g = t.file("slurm"), local = t.file("local");
  // Three one-CPU runs on a node of nproc CPUs: with 2 CPUs, two run and one waits. The
  // running ones wait at iteration 2000 (CDACN_PAUSE_AT) until the cancel's SIGTERM.
  const auto args = grid_args(g, "12000", "S,G,H", "1");
  const std::string marker = t.file("paused");
  ASSERT_EQ(
      run_process(with(args, {"--backend", "slurm"}), t.path(), {"CDACN_PAUSE_AT=2000:" + marker})
          .status,
      0);
  for (int i = 0; i < 1200 && !fs::exists(marker); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(fs::exists(marker)) << status_of(g);
  ASSERT_TRUE(wait_for(g, sysconf(_SC_NPROCESSORS_ONLN) == 2 ? "2 running" : "running",
                       std::chrono::seconds(120)))
      << status_of(g);
  const std::string status = status_of(g);
  if (sysconf(_SC_NPROCESSORS_ONLN) == 2) {
    EXPECT_NE(status.find("queued (Slurm job"), std::string::npos) << status;
  }
  EXPECT_NE(status.find("running (Slurm job"), std::string::npos) << status;
  const auto before = testing::lines_of(read_file(g + "/.slurm/jobs")).size();
  const auto again = run_process(with(args, {"--backend", "slurm"}), t.path());
  EXPECT_EQ(again.status, 0) << again.err;
  EXPECT_NE(again.err.find("0 submitted, 3 already queued or running"), std::string::npos)
      << again.err;
  EXPECT_EQ(testing::lines_of(read_file(g + "/.slurm/jobs")).size(), before);
  const auto cancel = run_process({CDACN_BINARY, "grid", "cancel", g}, t.path());
  EXPECT_EQ(cancel.status, 0) << cancel.err;
  EXPECT_NE(cancel.err.find("cancelled 3 Slurm job(s)"), std::string::npos) << cancel.err;
  for (int i = 0; i < 600 && !squeue().empty(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(squeue(), "");
  const std::string stopped = status_of(g);
  EXPECT_EQ(stopped.find("finished,"), std::string::npos) << stopped;
  EXPECT_NE(stopped.find("stopped at iteration"), std::string::npos) << stopped;
  // The local backend finishes what the cluster left, with the results of a straight run.
  auto reference = local_grid(grid_args(local, "12000", "S,G,H", "1"), t.path());
  const auto finish = run_process(args, t.path());
  ASSERT_EQ(finish.status, 0) << finish.err;
  ASSERT_EQ(reference.get(), 0);
  expect_same_runs(local, g, 3);
}

}  // namespace
}  // namespace cdacn
