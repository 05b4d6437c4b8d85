// The grid (grid/plan.hpp, grid/backend.hpp, `cdacn grid`): the thesis's 16 runs per seed and their
// names, the base presets, refusing to mix results, and a grid that is stopped and started again
// ending with the same results as one run straight through.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "core/run_lock.hpp"
#include "grid/backend.hpp"
#include "grid/plan.hpp"
#include "grid/status.hpp"
#include "nn/dense.hpp"
#include "test_util.hpp"
#include "train/config_file.hpp"
#include "train/presets.hpp"

namespace cdacn::train {
namespace {

namespace fs = std::filesystem;
using namespace cdacn::grid;
using agent::ActorRule;

std::string read(const fs::path& p) { return cdacn::testing::read_file(p); }

TEST(GridPlan, TheThesisGridIsSixteenRunsPerSeed) {
  GridSpec spec;  // defaults: the thesis
  spec.seeds = {0, 1, 2};
  const auto runs = plan_grid(spec, "/nonexistent-grid");
  ASSERT_EQ(runs.size(), 48u);
  std::set<std::string> dirs, variants;
  for (const auto& r : runs) {
    dirs.insert(r.dir);
    variants.insert(r.variant);
    EXPECT_TRUE(r.group == "acrobot-pixels" || r.group == "bounce-pixels") << r.group;
    EXPECT_EQ(r.status, RunStatus::New);
    EXPECT_EQ(r.config.run.seed, r.seed);
    EXPECT_EQ(r.config.run.iterations, 100'000);  // the thesis protocol
    EXPECT_EQ(r.dir,
              "/nonexistent-grid/" + r.group + "/" + r.variant + "/seed" + std::to_string(r.seed));
  }
  EXPECT_EQ(dirs.size(), 48u);
  EXPECT_EQ(variants, (std::set<std::string>{"C-DACN-S", "C-DACN-TD", "C-DACN-G", "C-DACN-H",
                                             "DACN-S", "DACN-TD", "DACN-G", "DACN-H"}));
}

TEST(GridPlan, BaselinesOverridesAndBasePresets) {
  GridSpec spec;
  spec.envs = {"pendulum", "acrobot"};
  spec.observation = Observation::State;
  spec.rules = {ActorRule::Gradient};
  spec.consolidated = {true};
  spec.baselines = {"ddpg", "td3"};
  spec.overrides = {{"run.iterations", "5000"}};
  const auto runs = plan_grid(spec, "g");
  ASSERT_EQ(runs.size(), 6u);
  EXPECT_EQ(runs[1].variant, "DDPG");
  EXPECT_EQ(runs[1].config.net.features, 400);  // the tuned Pendulum preset
  EXPECT_EQ(runs[4].variant, "DDPG");
  EXPECT_EQ(runs[4].config.run.env, "acrobot");
  EXPECT_EQ(runs[4].config.learner.gamma, 0.95);  // acrobot's settings, DDPG's switches
  EXPECT_EQ(runs[4].config.learner.tau, 0.001);
  EXPECT_EQ(runs[5].variant, "TD3");
  EXPECT_TRUE(runs[5].config.net.twin_critics);
  for (const auto& r : runs) EXPECT_EQ(r.config.run.iterations, 5000);
  EXPECT_EQ(base_config("pendulum", "pixels").run.observation, Observation::Pixels);
  EXPECT_EQ(base_config("bounce", "state").run.env, "bounce");
  EXPECT_THROW(base_config("atari", "state"), Error);
  EXPECT_THROW(base_config("acrobot", "rgb"), Error);
}

TEST(GridPlan, BadSpecsAreErrors) {
  const auto expect_error = [](GridSpec s) { EXPECT_THROW(plan_grid(s, "g"), Error); };
  GridSpec s;
  s.rules = {ActorRule::Sample, ActorRule::Sample};
  expect_error(s);
  s = {};
  s.consolidated = {true, true};
  expect_error(s);
  s = {};
  s.envs = {};
  expect_error(s);
  s = {};
  s.baselines = {"sac"};
  expect_error(s);
  s = {};
  s.overrides = {{"agent.gamma", "2"}};
  expect_error(s);
  s = {};
  s.seeds = {};
  expect_error(s);
  s = {};
  s.rules = {};  // no rules and no baselines: nothing to run
  expect_error(s);
  s.baselines = {"td3"};  // baselines only: fine
  EXPECT_EQ(plan_grid(s, "g").size(), 2u);
}

// The defaults are the name tables, not copies of them: a rule added to agent::ActorRule's
// table is in the thesis grid without an edit here or in the command.
TEST(GridPlan, DefaultsAreEveryNameOfTheTables) {
  const GridSpec d;
  EXPECT_EQ(d.rules, agent::actor_rule_names().values());
  EXPECT_EQ(d.rules.size(), 4u);
  EXPECT_EQ(d.consolidated, architecture_names().values());
  EXPECT_EQ(d.consolidated, (std::vector<bool>{true, false}));
  EXPECT_EQ(d.observation, Observation::Pixels);
  EXPECT_EQ(architecture_names().parse("consolidated"), true);
  EXPECT_EQ(architecture_names().parse("separate"), false);
}

// Every --backend name has an implementation, and `grid status` / `grid cancel` ask each.
TEST(GridBackends, EveryNameMakesABackendAndStatusAsksThemAll) {
  std::ostringstream log;
  EXPECT_EQ(backend_names().labels(), (std::vector<std::string>{"local", "slurm"}));
  for (const BackendKind kind : backend_names().values())
    EXPECT_NE(make_backend(kind, {}, log), nullptr) << backend_names().name(kind);
  EXPECT_EQ(all_backends(log).size(), backend_names().values().size());
  // Each backend refuses the other's options.
  BackendOptions cpus;
  cpus.cpus = 2;
  EXPECT_NE(cdacn::testing::error_of([&] {
              make_backend(BackendKind::Slurm, cpus, log);
            }).find("--cpus is the local backend's budget"),
            std::string::npos);
  BackendOptions slurm;
  slurm.slurm.partition = "main";
  EXPECT_NE(cdacn::testing::error_of([&] {
              make_backend(BackendKind::Local, slurm, log);
            }).find("need --backend slurm"),
            std::string::npos);
  EXPECT_EQ(cpu_budget(cpus), 2);
  EXPECT_GE(cpu_budget({}), 1);
}

// `grid status` reads metrics.csv by column name (the header's order is the file's own); a
// run whose metrics.csv holds a bad line is one "damaged" line, not fatal to the whole status.
TEST(GridStatus, ReadsMetricsByNameAndSurvivesBadLines) {
  cdacn::testing::TempDir grid("cdacn-grid-status");
  GridSpec spec;
  spec.envs = {"pendulum"};
  spec.observation = Observation::State;
  spec.rules = {ActorRule::Gradient};
  spec.consolidated = {true};
  spec.seeds = {0, 1, 2};
  const auto runs = plan_grid(spec, grid.path().string());
  for (const auto& r : runs) {
    fs::create_directories(r.dir);
    std::ofstream(r.dir + "/config.toml") << r.config.to_toml();
  }
  // seed0: finished; avg_reward is not the second column of this (older-ordered) file.
  std::ofstream(runs[0].dir + "/metrics.csv")
      << "avg_q,iteration,avg_reward\n1,0,-2\n3,2000,-0.25\n";
  std::ofstream(runs[0].dir + "/model.pt") << "x";
  // seed1: a garbage row in the middle (damaged) and an unparsable timing line.
  std::ofstream(runs[1].dir + "/metrics.csv") << "iteration,avg_reward,avg_q\nx,y\n2000,1,1\n";
  std::ofstream(runs[1].dir + "/timing.csv") << "iteration,wall_seconds\n0,zero\n2000,oops\n";
  // seed2: stopped, its last line cut mid-write.
  std::ofstream(runs[2].dir + "/metrics.csv")
      << "iteration,avg_reward,avg_q\n0,1,1\n2000,1,1\n4000,0.";
  record_grid_runs(grid.path().string(), runs);
  {
    // seed3: stopped (SIGTERM, scancel) after its checkpoint at 1500, its last row at 1000.
    GridSpec more = spec;
    more.seeds = {3};
    const auto extra = plan_grid(more, grid.path().string());
    fs::create_directories(extra[0].dir + "/checkpoint");
    std::ofstream(extra[0].dir + "/config.toml") << extra[0].config.to_toml();
    std::ofstream(extra[0].dir + "/metrics.csv") << "iteration,avg_reward,avg_q\n0,1,1\n1000,1,1\n";
    std::ofstream(extra[0].dir + "/checkpoint/progress.json") << R"({"iteration": 1500})";
    record_grid_runs(grid.path().string(), extra);
  }
  {
    // seed4: crashed (a backend appended killed_by_signal_line); seed5: crashed, then resumed
    // and evaluated again, so the crash is history and the run is stopped.
    GridSpec more = spec;
    more.seeds = {4, 5};
    const auto extra = plan_grid(more, grid.path().string());
    for (const auto& r : extra) {
      fs::create_directories(r.dir);
      std::ofstream(r.dir + "/config.toml") << r.config.to_toml();
      std::ofstream(r.dir + "/metrics.csv") << "iteration,avg_reward,avg_q\n0,1,1\n";
    }
    const std::string crash = killed_by_signal_line(SIGABRT);
    EXPECT_EQ(crash, "cdacn grid: FAILED: cdacn train was killed by signal 6 (SIGABRT)");
    std::ofstream(extra[0].dir + ".log") << "eval @ 0: avg reward/step -0.1\n" << crash << "\n";
    std::ofstream(extra[1].dir + ".log") << "eval @ 0: avg reward/step -0.1\n"
                                         << crash << "\neval @ 2000: avg reward/step 0\n";
    record_grid_runs(grid.path().string(), extra);
  }
  std::ostringstream out, log;
  ASSERT_NO_THROW(print_grid_status(grid.path().string(), out, log));
  const auto lines = cdacn::testing::lines_of(out.str());
  ASSERT_EQ(lines.size(), 7u) << out.str();
  EXPECT_EQ(lines[0], runs[0].dir + "  finished, avg reward -0.25");
  EXPECT_EQ(lines[1], runs[1].dir + "  damaged: '" + runs[1].dir +
                          "/metrics.csv' line 2: 2 fields, the header has 3");
  EXPECT_EQ(lines[2], runs[2].dir + "  stopped at iteration 2000 (resumable: run the grid again)");
  EXPECT_EQ(lines[3], (fs::path(runs[2].dir).parent_path() / "seed3").string() +
                          "  stopped at iteration 1500 (its checkpoint; resumable: run the grid "
                          "again)");
  const std::string seeds = fs::path(runs[2].dir).parent_path().string();
  EXPECT_EQ(lines[4], seeds +
                          "/seed4  failed: cdacn grid: FAILED: cdacn train was killed by "
                          "signal 6 (SIGABRT)");
  EXPECT_EQ(lines[5], seeds + "/seed5  stopped at iteration 0 (resumable: run the grid again)");
  EXPECT_EQ(lines[6], "6 runs: 1 finished 3 stopped 1 failed 1 damaged");
}

TEST(GridPlan, StatusFromDiskAndRefusingAnotherConfiguration) {
  const cdacn::testing::TempDir tmp("cdacn-grid");
  const std::string root = tmp.path().string();
  GridSpec spec;
  spec.envs = {"pendulum"};
  spec.observation = Observation::State;
  spec.rules = {ActorRule::Gradient};
  spec.consolidated = {true};
  spec.seeds = {0, 1};
  auto runs = plan_grid(spec, root);
  fs::create_directories(runs[0].dir);
  std::ofstream(runs[0].dir + "/config.toml") << runs[0].config.to_toml();
  fs::create_directories(runs[1].dir);
  std::ofstream(runs[1].dir + "/config.toml") << runs[1].config.to_toml();
  std::ofstream(runs[1].dir + "/model.pt") << "x";
  // A run written before a key existed (the key missing from its file) still matches.
  std::string older = runs[1].config.to_toml();
  const auto at = older.find("demo_fraction = 0.0\n");
  ASSERT_NE(at, std::string::npos);
  older.erase(at, std::string("demo_fraction = 0.0\n").size());
  std::ofstream(runs[1].dir + "/config.toml") << older;
  runs = plan_grid(spec, root);
  EXPECT_EQ(runs[0].status, RunStatus::Interrupted);
  EXPECT_EQ(runs[1].status, RunStatus::Finished);
  spec.overrides = {{"agent.gamma", "0.9"}};
  EXPECT_THROW(plan_grid(spec, root), Error);  // would mix two configurations
}

// A config recorded before run.learner existed, as it was written then (without the key).
void write_without_learner_key(const GridRun& r) {
  std::string text = r.config.to_toml();
  const auto at = text.find("learner = \"auto\"\n");
  ASSERT_NE(at, std::string::npos);
  text.erase(at, std::string("learner = \"auto\"\n").size());
  fs::create_directories(r.dir);
  std::ofstream(r.dir + "/config.toml") << text;
}

TEST(GridPlan, ARunFromBeforeTheLearnerKeyResumesWhereAutoMeansLibTorch) {
  // Such a run reads as run.learner = libtorch (what ran then). From pixels the grid's `auto`
  // is LibTorch as well, so the grid resumes it; from state `auto` is the fused learner, which
  // rounds differently, so mixing the two is refused.
  const cdacn::testing::TempDir tmp("cdacn-grid");
  const std::string root = tmp.path().string();
  GridSpec spec;
  spec.envs = {"bounce"};
  spec.observation = Observation::Pixels;
  spec.rules = {ActorRule::Gradient};
  spec.consolidated = {true};
  spec.seeds = {0};
  // A recorded config without run.learner ran LibTorch's path; auto now picks the fused
  // learner: the grid refuses to plan it as the same run, unless run.learner = libtorch is given.
  write_without_learner_key(plan_grid(spec, root)[0]);
  EXPECT_THROW(plan_grid(spec, root), Error);
  spec.overrides = {{"run.learner", "libtorch"}};
  EXPECT_EQ(plan_grid(spec, root)[0].status, RunStatus::Interrupted);
  spec.overrides = {};
  spec.observation = Observation::State;
  write_without_learner_key(plan_grid(spec, root)[0]);
  EXPECT_THROW(plan_grid(spec, root), Error);
  spec.overrides = {{"run.learner", "libtorch"}};
  EXPECT_EQ(plan_grid(spec, root)[0].status, RunStatus::Interrupted);
}

TEST(GridPlan, ConfigsRoundTripThroughTheFileTheChildReads) {
  // The grid hands each child its config as TOML (--config over the default preset); the child
  // must resolve exactly the planned config, or a restarted grid would refuse its own runs.
  GridSpec spec;
  spec.envs = {"acrobot", "bounce", "pendulum"};
  spec.baselines = {"ddpg", "td3"};
  const cdacn::testing::TempDir tmp("cdacn-grid");
  for (const auto& r : plan_grid(spec, "g")) {
    const std::string f = tmp.write("roundtrip.toml", r.config.to_toml());
    TrainConfig back = preset("quick");
    load_toml(back, f);
    EXPECT_EQ(back.to_toml(), r.config.to_toml()) << r.dir;
  }
}

int run_cli(const std::string& args) {
  const int rc = std::system((std::string(CDACN_BINARY) + " " + args + " >/dev/null 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// Starts `cdacn <args>` in a child process with CDACN_PAUSE_AT=700:<marker>, its output to
// `log`, and waits up to three minutes for a run of it to reach the pause; the child's pid, or -1
// when no run got there.
pid_t start_paused_at_700(const std::string& args, const std::string& marker,
                          const std::string& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string cmd = "CDACN_PAUSE_AT=700:" + marker + " exec " + CDACN_BINARY + " " + args +
                            " >" + log + " 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  const auto until = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  while (!fs::exists(marker) && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  return fs::exists(marker) ? pid : -1;
}

// One pendulum run of 1500 iterations with checkpoints every 200 (so at 600 before the pause).
constexpr const char* kOneRun =
    "grid --envs pendulum --observation state --rules G --arch consolidated --seeds 1 "
    "--set run.iterations=1500 --set run.eval_every=250 --set run.eval_steps=50 "
    "--set agent.warmup=100 --set agent.eps_decay=1000 --set run.checkpoint_every=200 --out ";

// What `grid` prints and exits with: stderr, stdout and the status.
cdacn::testing::Process run_grid(const std::string& root, std::vector<std::string> args) {
  args.insert(args.begin(), {CDACN_BINARY, "grid"});
  return cdacn::testing::run_process(args, root);
}

// An unknown name is one line naming the flag and every known value, before anything is
// planned or written.
TEST(GridCli, UnknownNamesAreOneLineNamingTheFlagAndTheKnownValues) {
  const cdacn::testing::TempDir tmp("cdacn-grid");
  const std::string root = tmp.path().string();
  const std::string out = root + "/g";
  const struct {
    std::vector<std::string> args;
    std::string message;
  } cases[] = {
      {{"--rules", "G,Q"}, "--rules: unknown actor rule 'Q' (known: S, TD, G, H)"},
      {{"--arch", "shared"},
       "--arch: unknown architecture 'shared' (known: consolidated, separate)"},
      {{"--observation", "rgb"}, "--observation: unknown observation 'rgb' (known: state, pixels)"},
      {{"--backend", "pbs"}, "--backend: unknown backend 'pbs' (known: local, slurm)"},
  };
  for (const auto& c : cases) {
    std::vector<std::string> args{"--out", out, "--dry-run"};
    args.insert(args.end(), c.args.begin(), c.args.end());
    const auto r = run_grid(root, args);
    EXPECT_EQ(r.status, 2) << c.message;
    EXPECT_EQ(r.err, "cdacn: error: " + c.message + "\n");
    EXPECT_FALSE(fs::exists(out));
  }
}

// Without --rules, --arch or --observation the command plans GridSpec's defaults: the thesis's
// 16 runs per seed, from pixels.
TEST(GridCli, TheDefaultsAreTheSpecsDefaults) {
  const cdacn::testing::TempDir tmp("cdacn-grid");
  const std::string root = tmp.path().string();
  const auto r = run_grid(root, {"--out", root + "/g", "--dry-run"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto listed = cdacn::testing::lines_of(r.out);
  const auto planned = plan_grid(GridSpec{}, root + "/g");
  ASSERT_EQ(listed.size(), planned.size());
  ASSERT_EQ(listed.size(), 16u);
  for (std::size_t i = 0; i < planned.size(); ++i)
    EXPECT_EQ(listed[i].substr(0, listed[i].find('\t')), planned[i].dir);
  EXPECT_NE(r.err.find("cdacn grid: 16 runs in " + root + "/g (0 finished, 0 to resume, 16 new)"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(root + "/g"));  // a dry run writes nothing
}

const char* const kTinyGrid =
    "grid --envs pendulum --observation state --rules G,TD --arch consolidated --seeds 2 "
    "--set run.iterations=1500 --set run.eval_every=250 --set run.eval_steps=50 "
    "--set agent.warmup=100 --set agent.eps_decay=1000 --set run.checkpoint_every=200 --out ";

TEST(GridCli, StoppedAndRestartedGridEqualsOneStraightThrough) {
  const cdacn::testing::TempDir tmp("cdacn-grid");
  const std::string root = tmp.path().string();
  ASSERT_EQ(run_cli(std::string(kTinyGrid) + root + "/straight"), 0);

  // Every run of the grid waits after iteration 700 (CDACN_PAUSE_AT) until a signal arrives,
  // so the grid is stopped at a known moment and cannot finish first.
  const pid_t pid = start_paused_at_700(std::string(kTinyGrid) + root + "/stopped",
                                        root + "/paused", "/dev/null");
  ASSERT_GT(pid, 0) << "no run of the grid reached iteration 700";
  kill(pid, SIGINT);
  int st = 0;
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 128 + SIGINT);
  // The run that paused wrote its checkpoint at exactly iteration 700 (a run started beside it
  // stops wherever it is, at 700 or before).
  int at_pause = 0;
  for (const auto& e : fs::recursive_directory_iterator(fs::path(root) / "stopped"))
    if (e.path().filename() == "progress.json") {
      const auto iteration = nlohmann::json::parse(read(e.path()))["iteration"].get<int>();
      EXPECT_LE(iteration, 700) << e.path();
      at_pause += iteration == 700;
    }
  EXPECT_GE(at_pause, 1);
  EXPECT_FALSE(fs::exists(fs::path(root) / "stopped/pendulum-state/C-DACN-G/seed0/model.pt"));

  ASSERT_EQ(run_cli(std::string(kTinyGrid) + root + "/stopped"), 0);  // continues
  for (const char* v : {"C-DACN-G", "C-DACN-TD"})
    for (const char* seed : {"seed0", "seed1"}) {
      const fs::path rel = fs::path("pendulum-state") / v / seed / "metrics.csv";
      EXPECT_EQ(read(fs::path(root) / "straight" / rel), read(fs::path(root) / "stopped" / rel))
          << rel;
    }
  EXPECT_EQ(run_cli("grid --out " + root + " --rules X"), 2);
  EXPECT_EQ(run_cli("grid --out " + root + " --seeds 0"), 2);
}

// A run that crashes (here SIGSEGV, sent while it waits at iteration 700) wrote no error line:
// the grid says how it died, in its own log and in the run's, exits 1, and `grid status` shows
// the run as failed, not as stopped; the same grid again resumes it from its last checkpoint and
// ends where a run that never crashed ends.
TEST(GridCli, ACrashedRunIsFailedInStatusAndTheGridAgainFinishesIt) {
  const std::string one_run = kOneRun;
  const cdacn::testing::TempDir tmp("cdacn-grid");
  const std::string root = tmp.path().string();
  ASSERT_EQ(run_cli(one_run + root + "/straight"), 0);
  const std::string grid_log = root + "/grid.log";
  const pid_t grid = start_paused_at_700(one_run + root + "/crashed", root + "/paused", grid_log);
  ASSERT_GT(grid, 0);
  const std::string run = root + "/crashed/pendulum-state/C-DACN-G/seed0";
  const auto child = RunLock::holder(run);
  ASSERT_TRUE(child.has_value());
  kill(*child, SIGSEGV);
  int st = 0;
  waitpid(grid, &st, 0);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 1);
  const std::string said = "cdacn grid: FAILED: cdacn train was killed by signal 11 (SIGSEGV)";
  EXPECT_NE(
      read(grid_log).find("cdacn grid: FAILED " + run +
                          " (cdacn train was killed by signal 11 (SIGSEGV); see " + run + ".log)"),
      std::string::npos)
      << read(grid_log);
  EXPECT_EQ(cdacn::testing::lines_of(read(run + ".log")).back(), said);
  // What the run wrote itself (core/crash_report.hpp), with the stack after it.
  EXPECT_NE(read(run + ".log")
                .find("cdacn train: crashed with SIGSEGV (signal 11) after "
                      "iteration 700; the stack follows\n"),
            std::string::npos)
      << read(run + ".log");
  const std::string status_log = root + "/status.log";
  const auto status = [&] {
    EXPECT_EQ(std::system((std::string(CDACN_BINARY) + " grid status " + root + "/crashed >" +
                           status_log + " 2>&1")
                              .c_str()),
              0);
    return read(status_log);
  };
  EXPECT_NE(status().find(run + "  failed: " + said + "\n1 runs: 1 failed\n"), std::string::npos)
      << read(status_log);
  EXPECT_FALSE(fs::exists(fs::path(run) / "model.pt"));

  ASSERT_EQ(run_cli(one_run + root + "/crashed"), 0);
  EXPECT_NE(status().find("1 runs: 1 finished"), std::string::npos) << read(status_log);
  const fs::path rel = "pendulum-state/C-DACN-G/seed0";
  for (const char* file : {"metrics.csv", "episodes.csv"})
    EXPECT_EQ(read(fs::path(root) / "straight" / rel / file), read(fs::path(run) / file)) << file;
}

// A kOneRun grid in <tmp>/<name> whose run waits at iteration 700: the grid's pid, the run's
// directory and the pid of its `cdacn train`.
struct PausedGrid {
  explicit PausedGrid(const std::string& name)
      : dir(root + "/" + name), run(dir + "/pendulum-state/C-DACN-G/seed0") {
    grid = start_paused_at_700(std::string(kOneRun) + dir, root + "/paused", log);
    if (const auto holder = grid > 0 ? RunLock::holder(run) : std::nullopt) child = *holder;
  }
  // The grid's exit status (-1 if it did not exit).
  int exit_status() const {
    int st = 0;
    waitpid(grid, &st, 0);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  }
  const cdacn::testing::TempDir tmp{"cdacn-grid"};
  const std::string root = tmp.path().string(), log = root + "/grid.log", dir, run;
  pid_t grid = -1, child = -1;
};

// A run that crashes while the grid stops (as the campaign's bounce DACN-TD did: SIGABRT inside
// oneDNN's gemm as the grid's SIGTERM reached it) is a failure too, not a stop: the FAILED lines
// in both logs, exit 1 rather than 143, and `grid status` says failed.
TEST(GridCli, ARunCrashingWhileTheGridStopsIsFailedNotStopped) {
  const PausedGrid g("crashed");
  ASSERT_GT(g.child, 0) << "the run did not reach its pause";
  // The grid's signal is pending before the run dies, so the grid sees the death mid-stop.
  kill(g.grid, SIGTERM);
  kill(g.child, SIGABRT);
  EXPECT_EQ(g.exit_status(), 1) << read(g.log);
  const std::string said = "cdacn grid: FAILED: cdacn train was killed by signal 6 (SIGABRT)";
  const std::string log = read(g.log);
  EXPECT_NE(log.find("cdacn grid: FAILED " + g.run +
                     " (cdacn train was killed by signal 6 (SIGABRT); see " + g.run + ".log)\n"),
            std::string::npos)
      << log;
  EXPECT_EQ(log.find("cdacn grid: stopped " + g.run), std::string::npos) << log;
  EXPECT_NE(log.find("cdacn grid: 1 run(s) failed\ncdacn grid: stopped; run the same command "
                     "again to continue\n"),
            std::string::npos)
      << log;
  EXPECT_EQ(cdacn::testing::lines_of(read(g.run + ".log")).back(), said);
  const auto status = run_grid(g.root, {"status", g.dir});
  EXPECT_EQ(status.status, 0) << status.err;
  EXPECT_NE(status.out.find(g.run + "  failed: " + said + "\n1 runs: 1 failed\n"),
            std::string::npos)
      << status.out;
}

// A SIGTERM sent to one run (not to the grid) is that run's stop: it writes its checkpoint, the
// grid says so and goes on, and exits 1 (not every run finished) without calling it failed;
// the same grid again finishes it.
TEST(GridCli, ARunStoppedOnItsOwnIsStoppedNotFailed) {
  const PausedGrid g("one");
  ASSERT_GT(g.child, 0) << "the run did not reach its pause";
  kill(g.child, SIGTERM);
  EXPECT_EQ(g.exit_status(), 1) << read(g.log);
  const std::string log = read(g.log);
  EXPECT_NE(log.find("cdacn grid: stopped " + g.run +
                     " (checkpoint written)\n"
                     "cdacn grid: 1 run(s) stopped by a signal sent to them\n"
                     "cdacn grid: stopped; run the same command again to continue\n"),
            std::string::npos)
      << log;
  EXPECT_EQ(log.find("FAILED"), std::string::npos) << log;
  EXPECT_EQ(
      nlohmann::json::parse(read(fs::path(g.run) / "checkpoint" / "progress.json"))["iteration"],
      700);
  const auto status = run_grid(g.root, {"status", g.dir});
  EXPECT_NE(status.out.find(g.run + "  stopped at iteration 700"), std::string::npos) << status.out;
  ASSERT_EQ(run_cli(std::string(kOneRun) + g.dir), 0);
  EXPECT_TRUE(fs::exists(fs::path(g.run) / "model.pt"));
}

// A grid killed with SIGKILL cannot forward anything, yet its runs must not go on beside the
// next grid: each child gets SIGTERM when the grid dies (PR_SET_PDEATHSIG), writes its
// checkpoint and exits; while it still runs, a second grid on the same directory is refused
// with the run and its pid, before it starts anything.
TEST(GridCli, AKilledGridTakesItsRunsWithItAndNoSecondGridWritesBesideThem) {
  const std::string one_run = kOneRun;
  const cdacn::testing::TempDir tmp("cdacn-grid");
  const std::string root = tmp.path().string();
  ASSERT_EQ(run_cli(one_run + root + "/straight"), 0);
  const pid_t grid = start_paused_at_700(one_run + root + "/killed", root + "/paused", "/dev/null");
  ASSERT_GT(grid, 0);
  const std::string run = root + "/killed/pendulum-state/C-DACN-G/seed0";
  const auto child = RunLock::holder(run);
  ASSERT_TRUE(child.has_value());
  EXPECT_NE(*child, grid);

  // A second grid on the directory while the first runs: refused, naming the first grid.
  const std::string second_log = root + "/second.log";
  const auto second = [&] {
    const int rc = std::system(
        (std::string(CDACN_BINARY) + " " + one_run + root + "/killed >" + second_log + " 2>&1")
            .c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  };
  EXPECT_EQ(second(), 2);
  EXPECT_NE(read(second_log)
                .find("cdacn: error: grid directory '" + root +
                      "/killed' is in use by "
                      "another cdacn process (pid " +
                      std::to_string(grid) + ")"),
            std::string::npos)
      << read(second_log);

  kill(grid, SIGKILL);
  waitpid(grid, nullptr, 0);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(1);
  while (RunLock::holder(run) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_FALSE(RunLock::holder(run).has_value()) << "the killed grid's run is still running";
  EXPECT_EQ(
      nlohmann::json::parse(read(fs::path(run) / "checkpoint" / "progress.json"))["iteration"],
      700);
  {
    // A run still held by another process (as a killed grid's child writing its checkpoint):
    // the grid names it and starts nothing.
    const RunLock orphan(run);
    EXPECT_EQ(second(), 2);
    const std::string said = read(second_log);
    EXPECT_NE(said.find("cdacn: error: grid: " + run + " is in use by another cdacn process (pid " +
                        std::to_string(getpid()) + ")"),
              std::string::npos)
        << said;
    EXPECT_EQ(said.find("start"), std::string::npos) << said;
  }
  ASSERT_EQ(run_cli(one_run + root + "/killed"), 0);
  const fs::path rel = "pendulum-state/C-DACN-G/seed0";
  EXPECT_EQ(read(fs::path(root) / "straight" / rel / "metrics.csv"),
            read(fs::path(run) / "metrics.csv"));
  EXPECT_EQ(read(fs::path(root) / "straight" / rel / "episodes.csv"),
            read(fs::path(run) / "episodes.csv"));
}

}  // namespace
}  // namespace cdacn::train
