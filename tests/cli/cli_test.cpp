// The cdacn command-line tool, run as a real process (CDACN_BINARY) with stdout and stderr
// captured to files: rollout against hand-computed Pendulum-v1 steps, the error contract
// (exit 2, one "cdacn: error:" line, nothing on stdout) for every bad input, render, demo,
// check and envs.
//
// Every launch of the binary costs ~0.8 s of CPU before main() (it links libtorch, whose
// static initialisers register thousands of operators), so the tests batch their checks into
// few launches and run the error table two processes at a time.
#include <fcntl.h>
#include <gif_lib.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "env/registry.hpp"
#include "render/image_io.hpp"
#include "test_util.hpp"

extern char** environ;

namespace fs = std::filesystem;
using cdacn::render::RgbImage;

namespace {

std::string slurp(const std::string& path) { return cdacn::testing::read_file(path); }
using cdacn::testing::lines_of;

struct TempDir : cdacn::testing::TempDir {
  TempDir() : cdacn::testing::TempDir("cdacn_cli") {}
};

struct Result {
  int status = -1;  // exit status; -signal if killed (a crash)
  std::string out, err;
};

struct Launch {
  std::vector<std::string> args;
  std::string stdin_path = "/dev/null";
};

class Runner {
 public:
  // Starts `cdacn args...`; returns the pid.
  pid_t start(const Launch& l, int slot) {
    std::vector<std::string> argv_s = {CDACN_BINARY};
    argv_s.insert(argv_s.end(), l.args.begin(), l.args.end());
    std::vector<char*> argv;
    for (auto& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, l.stdin_path.c_str(), O_RDONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 1, out_path(slot).c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    posix_spawn_file_actions_addopen(&fa, 2, err_path(slot).c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, CDACN_BINARY, &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw std::runtime_error("posix_spawn failed for " CDACN_BINARY);
    return pid;
  }

  Result finish(pid_t pid, int slot) {
    int ws = 0;
    waitpid(pid, &ws, 0);
    Result r;
    r.status = WIFEXITED(ws) ? WEXITSTATUS(ws) : -WTERMSIG(ws);
    r.out = slurp(out_path(slot));
    r.err = slurp(err_path(slot));
    return r;
  }

  Result run(const Launch& l) { return finish(start(l, 0), 0); }

  // Two at a time: the machine has two cores and each launch is CPU-bound start-up.
  std::vector<Result> run_all(const std::vector<Launch>& launches) {
    std::vector<Result> results(launches.size());
    for (std::size_t i = 0; i < launches.size(); i += 2) {
      const pid_t a = start(launches[i], 0);
      const bool two = i + 1 < launches.size();
      const pid_t b = two ? start(launches[i + 1], 1) : 0;
      results[i] = finish(a, 0);
      if (two) results[i + 1] = finish(b, 1);
    }
    return results;
  }

 private:
  std::string out_path(int slot) const { return dir_.file("out" + std::to_string(slot)); }
  std::string err_path(int slot) const { return dir_.file("err" + std::to_string(slot)); }
  TempDir dir_;
};

Result run(std::vector<std::string> args, std::string stdin_path = "/dev/null") {
  Runner r;
  return r.run({std::move(args), std::move(stdin_path)});
}

std::string describe(const Result& r) {
  return "exit " + std::to_string(r.status) + "\n--- stdout:\n" + r.out + "--- stderr:\n" + r.err;
}

// ---- Pendulum-v1, written from Gymnasium's equations (not from src/env/pendulum.cpp).
struct PendulumStep {
  double theta, theta_dot, reward;
};
PendulumStep pendulum_v1(double th, double thdot, double a, double g = 10.0) {
  const double dt = 0.05, l = 1.0, m = 1.0;
  const double u = std::clamp(2.0 * a, -2.0, 2.0);
  const double norm_th = std::remainder(th, 2.0 * M_PI);
  const double reward = -(norm_th * norm_th + 0.1 * thdot * thdot + 0.001 * u * u);
  const double new_thdot = std::clamp(
      thdot + (3.0 * g / (2.0 * l) * std::sin(th) + 3.0 / (m * l * l) * u) * dt, -8.0, 8.0);
  return {th + new_thdot * dt, new_thdot, reward};
}

// ---- GIF frames as a viewer composites them (the writer stores changed rectangles).
struct Gif {
  int width = 0, height = 0;
  std::vector<RgbImage> frames;
};
Gif decode_gif(const std::string& path) {
  int err = 0;
  GifFileType* gif = DGifOpenFileName(path.c_str(), &err);
  if (!gif) throw std::runtime_error("cannot open GIF " + path);
  if (DGifSlurp(gif) != GIF_OK) {
    DGifCloseFile(gif, &err);
    throw std::runtime_error("cannot decode GIF " + path);
  }
  Gif out{gif->SWidth, gif->SHeight, {}};
  RgbImage canvas(gif->SWidth, gif->SHeight);
  for (int i = 0; i < gif->ImageCount; ++i) {
    const SavedImage& im = gif->SavedImages[i];
    const ColorMapObject* map = im.ImageDesc.ColorMap ? im.ImageDesc.ColorMap : gif->SColorMap;
    for (int y = 0; y < im.ImageDesc.Height; ++y)
      for (int x = 0; x < im.ImageDesc.Width; ++x) {
        const GifColorType c = map->Colors[im.RasterBits[y * im.ImageDesc.Width + x]];
        auto* p = &canvas.data[((im.ImageDesc.Top + y) * canvas.width + im.ImageDesc.Left + x) * 3];
        p[0] = c.Red;
        p[1] = c.Green;
        p[2] = c.Blue;
      }
    out.frames.push_back(canvas);
  }
  DGifCloseFile(gif, &err);
  return out;
}

bool factory_works(const cdacn::env::EnvInfo& info) {
  try {
    const auto env = info.make({});
    info.make_controller(*env);
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

TEST(Rollout, MatchesHandComputedPendulumStepsAndClipsActions) {
  TempDir dir;
  // Lines 3 and 5 are out of range: the env clips them to +1 and -1 (u = +2, -2).
  const auto actions = dir.write("a.csv", "0.5\n# comment\n\n-0.25\n5\n  -3  \r\n");
  const Result r = run({"rollout", "--env", "pendulum", "--state", "1,0.5", "--actions", actions});
  ASSERT_EQ(r.status, 0) << describe(r);
  EXPECT_EQ(r.err, "");
  const auto lines = lines_of(r.out);
  ASSERT_EQ(lines.size(), 4u) << r.out;
  EXPECT_EQ(lines[0].rfind("{\"t\":1,\"state\":[", 0), 0u) << "documented key order: " << lines[0];

  // Step 1 by hand: u = 1; reward -(1 + 0.1*0.25 + 0.001*1) = -1.026;
  // thdot' = 0.5 + (15 sin 1 + 3) * 0.05 = 1.2811032386; theta' = 1 + 0.05 thdot' = 1.0640551619.
  const auto j1 = nlohmann::json::parse(lines[0]);
  EXPECT_NEAR(j1["reward"].get<double>(), -1.026, 1e-12);
  EXPECT_NEAR(j1["state"][0].get<double>(), 1.0640551619302961, 1e-12);
  EXPECT_NEAR(j1["state"][1].get<double>(), 1.2811032386059225, 1e-12);

  double th = 1.0, thdot = 0.5;
  const double a[4] = {0.5, -0.25, 1.0, -1.0};  // what the env must see after clipping
  auto env = cdacn::env::make_env("pendulum");
  env->reset(0);
  const double s0[2] = {1.0, 0.5};
  env->set_physical_state(s0);
  for (int t = 0; t < 4; ++t) {
    const auto j = nlohmann::json::parse(lines[t]);
    const PendulumStep e = pendulum_v1(th, thdot, a[t]);
    EXPECT_EQ(j["t"], t + 1);
    ASSERT_EQ(j["state"].size(), 2u);
    EXPECT_NEAR(j["state"][0].get<double>(), e.theta, 1e-12) << "t=" << t + 1;
    EXPECT_NEAR(j["state"][1].get<double>(), e.theta_dot, 1e-12) << "t=" << t + 1;
    EXPECT_NEAR(j["reward"].get<double>(), e.reward, 1e-12) << "t=" << t + 1;
    EXPECT_EQ(j["terminated"], false);
    EXPECT_EQ(j["truncated"], false);
    th = e.theta;
    thdot = e.theta_dot;
    // The printed doubles round-trip: bit-identical to the same steps run in-process.
    const double act[1] = {a[t]};
    const auto step = env->step(act);
    EXPECT_EQ(j["state"][0].get<double>(), env->physical_state()[0]) << "t=" << t + 1;
    EXPECT_EQ(j["state"][1].get<double>(), env->physical_state()[1]) << "t=" << t + 1;
    EXPECT_EQ(j["reward"].get<double>(), step.reward) << "t=" << t + 1;
  }
}

TEST(Rollout, AppliesSettingsReadsStdinAndStopsWhenTheEpisodeEnds) {
  TempDir dir;
  const auto actions = dir.write("a.csv", "1\n1\n1\n");
  // g = 0: only the torque acts. A 2-step time limit cuts the 3-line file after step 2.
  // A negative first state value must not be taken for an option.
  const Result r = run({"rollout", "--env", "pendulum", "--set", "g=0", "--set",
                        "max_episode_steps=2", "--state", "-1,0", "--actions", "-"},
                       actions);
  ASSERT_EQ(r.status, 0) << describe(r);
  const auto lines = lines_of(r.out);
  ASSERT_EQ(lines.size(), 2u) << r.out;
  const auto j1 = nlohmann::json::parse(lines[0]), j2 = nlohmann::json::parse(lines[1]);
  // Step 1: u = 2, thdot' = 3*2*0.05 = 0.3, theta' = -0.985, reward -(1 + 0 + 0.004).
  EXPECT_NEAR(j1["state"][0].get<double>(), -0.985, 1e-12);
  EXPECT_NEAR(j1["state"][1].get<double>(), 0.3, 1e-12);
  EXPECT_NEAR(j1["reward"].get<double>(), -1.004, 1e-12);
  EXPECT_EQ(j1["truncated"], false);
  // Step 2: thdot' = 0.6, theta' = -0.955, reward -(0.985^2 + 0.1*0.09 + 0.004) = -0.983225.
  EXPECT_NEAR(j2["state"][0].get<double>(), -0.955, 1e-12);
  EXPECT_NEAR(j2["state"][1].get<double>(), 0.6, 1e-12);
  EXPECT_NEAR(j2["reward"].get<double>(), -0.983225, 1e-12);
  EXPECT_EQ(j2["t"], 2);
  EXPECT_EQ(j2["truncated"], true);
  EXPECT_EQ(j2["terminated"], false);
}

TEST(Rollout, WithoutStateStartsFromTheSeededReset) {
  TempDir dir;
  const auto actions = dir.write("a.csv", "0.3\n-0.7\n");
  const Result r = run({"rollout", "--env", "pendulum", "--seed", "7", "--actions", actions});
  ASSERT_EQ(r.status, 0) << describe(r);
  const auto lines = lines_of(r.out);
  ASSERT_EQ(lines.size(), 2u);
  auto env = cdacn::env::make_env("pendulum");
  env->reset(7);
  const auto s0 = env->physical_state();
  const double acts[2] = {0.3, -0.7};
  double th = s0[0], thdot = s0[1];
  for (int t = 0; t < 2; ++t) {
    const auto j = nlohmann::json::parse(lines[t]);
    const PendulumStep e = pendulum_v1(th, thdot, acts[t]);
    EXPECT_NEAR(j["state"][0].get<double>(), e.theta, 1e-12);
    EXPECT_NEAR(j["state"][1].get<double>(), e.theta_dot, 1e-12);
    EXPECT_NEAR(j["reward"].get<double>(), e.reward, 1e-12);
    th = e.theta;
    thdot = e.theta_dot;
  }
  // A different seed gives a different start, so --seed really reached reset().
  env->reset(0);
  EXPECT_NE(env->physical_state(), s0);
}

TEST(Cli, EveryBadInputIsOneErrorLineExitTwoAndNoOutput) {
  TempDir dir;
  const auto good = dir.write("good.csv", "0.1\n");
  const auto bad_token = dir.write("token.csv", "0.5\n\n# c\nabc\n");  // line 4
  const auto bad_nan = dir.write("nan.csv", "0.1\nNaN\n");
  const auto bad_inf = dir.write("inf.csv", "inf\n");
  const auto bad_count = dir.write("count.csv", "0.1\n0.2,0.3\n");
  const auto missing = dir.file("missing.csv");
  // A missing folder is created; a "folder" that is a regular file cannot be.
  const auto gif_under_a_file = dir.file("good.csv/x.gif");
  struct Case {
    std::vector<std::string> args;
    std::vector<std::string> says;  // substrings the message must contain
  };
  const std::vector<std::string> pend = {"rollout", "--env", "pendulum", "--actions"};
  auto rollout = [&](std::string file, std::vector<std::string> more) {
    std::vector<std::string> a = pend;
    a.push_back(std::move(file));
    a.insert(a.end(), more.begin(), more.end());
    return a;
  };
  const std::vector<Case> cases = {
      {{"rollout", "--env", "nope", "--actions", good}, {"unknown environment 'nope'", "pendulum"}},
      {rollout(good, {"--state", "1,2,3"}), {"--state", "3 values", "expected 2"}},
      {rollout(good, {"--state", "1,abc"}), {"--state", "'abc' is not a number"}},
      {rollout(good, {"--state", "nan,0"}), {"--state", "not finite"}},  // inf: same check
      {rollout(bad_token, {}), {bad_token, "line 4", "'abc' is not a number"}},
      {rollout(bad_nan, {}), {bad_nan, "line 2", "not finite"}},
      {rollout(bad_inf, {}), {bad_inf, "line 1", "not finite"}},
      {rollout(bad_count, {}), {bad_count, "line 2", "2 values, expected 1"}},
      {rollout(missing, {}), {missing, "No such file"}},
      {rollout(dir.file(""), {}), {"directory"}},
      {rollout(good, {"--set", "nokey=1"}), {"unknown pendulum setting 'nokey'", "max_torque"}},
      {rollout(good, {"--set", "g=abc"}), {"'g'", "not a number"}},
      {rollout(good, {"--set", "g"}), {"--set", "key=value"}},
      {rollout(good, {"--seed", "-1"}), {"--seed"}},
      {{"rollout", "--actions", good}, {"--env"}},
      {{"bogus"}, {"unknown command 'bogus'", "rollout"}},
      {{"render", "--env", "pendulum", "--out", gif_under_a_file, "--steps", "2"}, {"good.csv"}},
  };
  std::vector<Launch> launches;
  for (const auto& c : cases) launches.push_back({c.args});
  Runner runner;
  const auto results = runner.run_all(launches);
  for (std::size_t i = 0; i < cases.size(); ++i) {
    std::string cmd;
    for (const auto& a : cases[i].args) cmd += a + " ";
    const Result& r = results[i];
    EXPECT_EQ(r.status, 2) << cmd << "\n" << describe(r);
    EXPECT_EQ(r.out, "") << cmd;
    const auto lines = lines_of(r.err);
    ASSERT_EQ(lines.size(), 1u) << cmd << "\n" << r.err;
    EXPECT_EQ(lines[0].rfind("cdacn: error: ", 0), 0u) << cmd << "\n" << r.err;
    for (const auto& s : cases[i].says)
      EXPECT_NE(r.err.find(s), std::string::npos) << cmd << "\nwanted '" << s << "' in " << r.err;
  }
  EXPECT_FALSE(fs::exists(dir.file("no_dir")));
}

TEST(Render, WritesADecodableGifAndPngAndRefusesToOverwrite) {
  TempDir dir;
  const auto gif = dir.file("ep.gif"), png = dir.file("last.png");
  const Result r = run(
      {"render", "--env", "pendulum", "--out", gif, "--png", png, "--steps", "5", "--seed", "1"});
  ASSERT_EQ(r.status, 0) << describe(r);
  auto env = cdacn::env::make_env("pendulum");
  const Gif g = decode_gif(gif);
  EXPECT_EQ(g.width, env->spec().rgb_width);
  EXPECT_EQ(g.height, env->spec().rgb_height);
  ASSERT_EQ(g.frames.size(), 6u);  // the reset frame and one per step
  env->reset(1);
  EXPECT_EQ(g.frames[0].data, env->render_rgb().data) << "first frame = the seeded reset";
  EXPECT_NE(g.frames[5].data, g.frames[0].data);
  EXPECT_EQ(cdacn::render::read_png(png).data, g.frames[5].data) << "PNG = last frame";

  const std::string before = slurp(gif);
  const Result again = run({"render", "--env", "pendulum", "--out", gif, "--steps", "2"});
  EXPECT_EQ(again.status, 2) << describe(again);
  EXPECT_EQ(again.out, "");
  EXPECT_NE(again.err.find("already exists"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
  EXPECT_EQ(lines_of(again.err).size(), 1u);
  EXPECT_EQ(slurp(gif), before) << "the refused render must not touch the file";

  const auto nested = dir.file("new/folder/ep.gif");  // missing folders are created
  const Result made = run({"render", "--env", "pendulum", "--out", nested, "--steps", "2"});
  EXPECT_EQ(made.status, 0) << describe(made);
  EXPECT_EQ(decode_gif(nested).frames.size(), 3u);

  // --force, and the gray view: the 84x84 observation scaled 4x, r = g = b.
  const Result forced = run({"render", "--env", "pendulum", "--out", gif, "--force", "--view",
                             "gray", "--policy", "zero", "--steps", "3", "--seed", "1"});
  ASSERT_EQ(forced.status, 0) << describe(forced);
  const Gif gray = decode_gif(gif);
  ASSERT_EQ(gray.frames.size(), 4u);
  ASSERT_EQ(gray.width, 336);
  ASSERT_EQ(gray.height, 336);
  std::vector<std::uint8_t> obs(cdacn::env::kPixelCount);
  env->reset(1);
  env->render_gray(obs);
  int mismatches = 0;
  for (int y = 0; y < 336; ++y)
    for (int x = 0; x < 336; ++x) {
      const auto c = gray.frames[0].at(x, y);
      const std::uint8_t v = obs[(y / 4) * 84 + x / 4];
      mismatches += c.r != v || c.g != v || c.b != v;
    }
  EXPECT_EQ(mismatches, 0);
}

TEST(Demo, WritesEveryWorkingEnvAndReportsTheOthers) {
  TempDir dir;
  const auto out = dir.file("demo");
  const Result r = run({"demo", "--out", out, "--steps", "2"});
  bool all_work = true;
  for (const auto& info : cdacn::env::registered_envs()) {
    const bool works = factory_works(info);
    all_work = all_work && works;
    const std::string gif = out + "/" + info.name + ".gif";
    if (works) {
      EXPECT_TRUE(fs::exists(gif)) << info.name;
      EXPECT_TRUE(fs::exists(out + "/" + info.name + ".png")) << info.name;
      EXPECT_EQ(decode_gif(gif).frames.size(), 3u) << info.name;
      EXPECT_NE(r.out.find(info.name + " "), std::string::npos) << r.out;
    } else {
      EXPECT_FALSE(fs::exists(gif)) << info.name;
      EXPECT_NE(r.err.find("cdacn: error: " + info.name + ":"), std::string::npos) << r.err;
    }
  }
  EXPECT_EQ(r.status, all_work ? 0 : 1) << describe(r);
  EXPECT_EQ(lines_of(r.out).size() + lines_of(r.err).size(), cdacn::env::registered_envs().size())
      << describe(r);
}

TEST(Demo, RunsOnASubsetAndReplacesItsOwnFiles) {
  TempDir dir;
  const auto out = dir.file("demo");
  fs::create_directories(out);
  std::ofstream(out + "/pendulum.gif") << "stale";
  const Result r = run({"demo", "--out", out, "--steps", "3", "--env", "pendulum"});
  ASSERT_EQ(r.status, 0) << describe(r);
  const auto lines = lines_of(r.out);
  ASSERT_EQ(lines.size(), 1u) << r.out;
  EXPECT_EQ(lines[0].rfind("pendulum ", 0), 0u) << lines[0];
  EXPECT_NE(lines[0].find("3 steps"), std::string::npos) << lines[0];
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(out)) files.push_back(e.path().filename());
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files, (std::vector<std::string>{"pendulum.gif", "pendulum.png"}));
  EXPECT_EQ(decode_gif(out + "/pendulum.gif").frames.size(), 4u);
}

TEST(Check, RunsTheCheckerAndPrintsTheReport) {
  const Result r = run({"check", "--env", "pendulum", "--steps", "400", "--seed", "2"});
  ASSERT_EQ(r.status, 0) << describe(r);
  EXPECT_NE(r.out.find("pendulum: env check passed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("steps 400, episodes finished 2"), std::string::npos) << r.out;
}

TEST(Envs, ListsEveryEnvironmentWithItsSpecAndSettings) {
  const Result r = run({"envs"});
  ASSERT_EQ(r.status, 0) << describe(r);
  for (const auto& info : cdacn::env::registered_envs())
    EXPECT_NE(r.out.find(info.name + ": " + info.description), std::string::npos) << info.name;
  EXPECT_NE(r.out.find("observation size 3"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("time limit 200 steps"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("max_torque = 2"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("physical state (--state): theta, theta_dot"), std::string::npos) << r.out;
}
