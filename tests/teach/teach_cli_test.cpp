// `cdacn record`, `cdacn play` and `cdacn video`, run as real processes (CDACN_BINARY).
// play runs on a pseudo-terminal that the test types into, as a person would, so the whole
// path (raw mode, keys, real-time steps, the file, restoring the terminal) is exercised.
//
// Every launch of the binary costs ~0.8 s of CPU before main() (libtorch's static
// initialisers), so the tests batch their checks into few launches.
#include <fcntl.h>
#include <gif_lib.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/ioctl.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "env/registry.hpp"
#include "teach/demonstrations.hpp"
#include "test_util.hpp"

extern char** environ;

namespace cdacn::teach {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string slurp(const std::string& path) { return cdacn::testing::read_file(path); }
using cdacn::testing::lines_of;

struct TempDir : cdacn::testing::TempDir {
  TempDir() : cdacn::testing::TempDir("cdacn_teach") {}
};

struct Result {
  int status = -1;  // exit status; -signal if killed
  std::string out, err;
};

std::vector<char*> argv_of(std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  return argv;
}

int wait_status(pid_t pid) {
  int ws = 0;
  waitpid(pid, &ws, 0);
  return WIFEXITED(ws) ? WEXITSTATUS(ws) : -WTERMSIG(ws);
}

// Runs `cdacn args...` with stdin from /dev/null, stdout and stderr to files.
Result run(std::vector<std::string> args) {
  TempDir dir;
  args.insert(args.begin(), CDACN_BINARY);
  auto argv = argv_of(args);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, dir.file("out").c_str(), O_WRONLY | O_CREAT, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, dir.file("err").c_str(), O_WRONLY | O_CREAT, 0644);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, CDACN_BINARY, &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error("posix_spawn failed");
  Result r;
  r.status = wait_status(pid);
  r.out = slurp(dir.file("out"));
  r.err = slurp(dir.file("err"));
  return r;
}

// Runs the argument lists two at a time (two cores; each launch is CPU-bound start-up).
template <class Cases>
std::vector<Result> run_all(const Cases& cases) {
  std::vector<Result> results(cases.size());
  for (std::size_t i = 0; i < cases.size(); i += 2) {
    std::thread other;
    if (i + 1 < cases.size())
      other = std::thread([&, i] { results[i + 1] = run(cases[i + 1].first); });
    results[i] = run(cases[i].first);
    if (other.joinable()) other.join();
  }
  return results;
}

std::string describe(const Result& r) {
  return "exit " + std::to_string(r.status) + "\n--- stdout:\n" + r.out + "--- stderr:\n" + r.err;
}

void expect_one_line_error(const Result& r, const std::string& fragment) {
  EXPECT_EQ(r.status, 2) << describe(r);
  EXPECT_EQ(r.err.rfind("cdacn: error: ", 0), 0u) << describe(r);
  EXPECT_EQ(lines_of(r.err).size(), 1u) << describe(r);
  EXPECT_NE(r.err.find(fragment), std::string::npos) << "expected '" << fragment << "'\n"
                                                     << describe(r);
}

// Replays every episode in a fresh environment built from the file's own settings;
// replay_episode throws if a return differs.
void expect_replays(const Demonstrations& d, const Overrides& settings = {}) {
  const auto env = env::make_env(d.env, settings);
  check_compatible(d, env->spec());
  for (const auto& ep : d.episodes) EXPECT_NO_THROW(replay_episode(*env, ep, {}));
}

// ---- record

TEST(RecordCli, WritesScriptedEpisodesThatReplayAndRefusesToOverwrite) {
  TempDir dir;
  const std::string out = dir.file("sub/bounce.jsonl");  // the folder is created
  Result r = run({"record", "--env", "bounce", "--teacher", "scripted", "--episodes", "2", "--seed",
                  "4", "--steps", "150", "--set", "paddle_speed=4", "--out", out});
  ASSERT_EQ(r.status, 0) << describe(r);
  const auto lines = lines_of(r.out);
  ASSERT_EQ(lines.size(), 3u) << r.out;
  EXPECT_EQ(lines[0].rfind("episode 1/2  seed 4  return ", 0), 0u) << lines[0];
  EXPECT_NE(lines[0].find("150 steps"), std::string::npos) << lines[0];
  EXPECT_EQ(lines[1].rfind("episode 2/2  seed 5  return ", 0), 0u) << lines[1];
  EXPECT_EQ(lines[2].rfind("wrote " + out + ": 2 episodes, 300 steps", 0), 0u) << lines[2];

  const Demonstrations d = read_demonstrations(out);
  EXPECT_EQ(d.env, "bounce");
  EXPECT_EQ(d.teacher, "scripted");
  EXPECT_EQ(d.env_config["paddle_speed"], 4.0);
  ASSERT_EQ(d.episodes.size(), 2u);
  EXPECT_EQ(d.episodes[0].seed, 4u);
  EXPECT_EQ(d.episodes[1].seed, 5u);
  EXPECT_EQ(d.episodes[0].actions.size(), 150u);
  expect_replays(d, {{"paddle_speed", "4"}});

  // The same output again: refused, untouched; with --force replaced.
  const std::string before = slurp(out);
  r = run({"record", "--env", "bounce", "--episodes", "1", "--steps", "5", "--out", out});
  expect_one_line_error(r, "already exists (use --force to overwrite it)");
  EXPECT_EQ(slurp(out), before);
  EXPECT_TRUE(r.out.empty());
  // acrobot-gymnasium ends at the goal, before its time limit: "(terminated)".
  r = run({"record", "--env", "acrobot-gymnasium", "--episodes", "1", "--out", out, "--force"});
  ASSERT_EQ(r.status, 0) << describe(r);
  EXPECT_NE(r.out.find("(terminated)"), std::string::npos) << r.out;
  const Demonstrations g = read_demonstrations(out);
  EXPECT_EQ(g.env, "acrobot-gymnasium");
  EXPECT_LT(g.episodes.at(0).actions.size(), 500u);
  expect_replays(g);
}

TEST(RecordCli, BadInputIsOneErrorLineAndWritesNothing) {
  TempDir dir;
  const std::string out = dir.file("x.jsonl");
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"record", "--env", "bounce", "--teacher", "human", "--out", out}, "cdacn play"},
      {{"record", "--env", "nope", "--out", out}, "unknown environment 'nope'"},
      {{"record", "--env", "bounce", "--episodes", "0", "--out", out}, "--episodes: 0 is outside"},
      {{"record", "--env", "bounce", "--steps", "x", "--out", out},
       "--steps: 'x' is not an integer"},
      {{"record", "--env", "bounce", "--set", "friction=-1", "--out", out}, "friction"},
      {{"record", "--env", "bounce"}, "--out is required"},
  };
  const auto results = run_all(cases);
  for (std::size_t i = 0; i < cases.size(); ++i) expect_one_line_error(results[i], cases[i].second);
  EXPECT_FALSE(fs::exists(out));
}

// ---- play, on a pseudo-terminal

// The master side of a pseudo-terminal whose slave is the child's stdin and stdout.
class PlaySession {
 public:
  explicit PlaySession(std::vector<std::string> args, const std::string& err_path) {
    master_ = posix_openpt(O_RDWR | O_NOCTTY);
    if (master_ < 0 || grantpt(master_) != 0 || unlockpt(master_) != 0)
      throw std::runtime_error("no pseudo-terminal");
    const std::string slave_name = ptsname(master_);
    winsize ws{};
    ws.ws_col = 100;
    ws.ws_row = 50;
    ioctl(master_, TIOCSWINSZ, &ws);
    slave_ = open(slave_name.c_str(), O_RDWR | O_NOCTTY);  // kept open: to check its mode later
    tcgetattr(slave_, &initial_);
    args.insert(args.begin(), CDACN_BINARY);
    auto argv = argv_of(args);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, slave_, 0);
    posix_spawn_file_actions_adddup2(&fa, slave_, 1);
    posix_spawn_file_actions_addopen(&fa, 2, err_path.c_str(), O_WRONLY | O_CREAT, 0644);
    posix_spawn_file_actions_addclose(&fa, master_);
    const int rc = posix_spawn(&pid_, CDACN_BINARY, &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw std::runtime_error("posix_spawn failed");
  }
  ~PlaySession() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    close(master_);
    close(slave_);
  }

  // Reads what the game drew until `text` appears after offset `from` (false on timeout).
  bool wait_for(const std::string& text, std::size_t from = 0, double seconds = 30) {
    const auto deadline = Clock::now() + std::chrono::duration<double>(seconds);
    while (screen_.find(text, from) == std::string::npos) {
      if (Clock::now() > deadline) return false;
      pump(50);
    }
    return true;
  }
  void type(const std::string& keys) {
    if (write(master_, keys.data(), keys.size()) != static_cast<ssize_t>(keys.size()))
      throw std::runtime_error("cannot type into the pseudo-terminal");
  }
  void signal(int sig) { kill(pid_, sig); }
  // Waits for the exit (reading the rest of the screen meanwhile); its status.
  int finish() {
    int ws = 0;
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    while (waitpid(pid_, &ws, WNOHANG) == 0) {
      if (Clock::now() > deadline) return -1000;
      pump(50);
    }
    pid_ = 0;
    pump(0);
    return WIFEXITED(ws) ? WEXITSTATUS(ws) : -WTERMSIG(ws);
  }
  const std::string& screen() const { return screen_; }
  const termios& initial_mode() const { return initial_; }
  termios mode() const {
    termios t{};
    tcgetattr(slave_, &t);
    return t;
  }

 private:
  void pump(int timeout_ms) {
    pollfd p{master_, POLLIN, 0};
    while (poll(&p, 1, timeout_ms) > 0 && (p.revents & POLLIN)) {
      char buf[65536];
      const ssize_t n = read(master_, buf, sizeof buf);
      if (n <= 0) return;
      screen_.append(buf, static_cast<std::size_t>(n));
      timeout_ms = 0;
    }
  }
  int master_ = -1, slave_ = -1;
  pid_t pid_ = 0;
  termios initial_{};
  std::string screen_;
};

bool same_mode(const termios& a, const termios& b) {
  return a.c_lflag == b.c_lflag && a.c_iflag == b.c_iflag && a.c_cc[VMIN] == b.c_cc[VMIN];
}

TEST(PlayCli, APersonPlaysTwoEpisodesQuitsAndEveryEpisodeReplays) {
  TempDir dir;
  const std::string out = dir.file("human.jsonl");
  // Sticky keys (--hold 0) make the recorded actions independent of timing.
  PlaySession s({"play", "bounce", "--episodes", "2", "--seed", "3", "--steps", "60", "--fps", "40",
                 "--hold", "0", "--out", out},
                dir.file("err"));
  ASSERT_TRUE(s.wait_for("bounce  episode 1/2  seed 3  press space to start"))
      << s.screen().substr(0, 500);
  EXPECT_NE(s.screen().find("\x1b[?1049h"), std::string::npos);  // alternate screen
  EXPECT_FALSE(same_mode(s.mode(), s.initial_mode())) << "raw mode while playing";
  s.type("d");  // starts the episode (not an action)
  ASSERT_TRUE(s.wait_for("episode 1/2  step "));
  s.type("\x1b[C");  // right arrow: right until the episode ends
  ASSERT_TRUE(s.wait_for("episode 2/2  seed 4  press"));
  std::size_t mark = s.screen().size();
  s.type(" ");
  ASSERT_TRUE(s.wait_for("episode 2/2  step ", mark));
  s.type("a");
  mark = s.screen().size();
  ASSERT_TRUE(s.wait_for("<<", mark));  // moving left is on screen
  s.type("q");
  EXPECT_EQ(s.finish(), 0) << slurp(dir.file("err"));
  EXPECT_TRUE(same_mode(s.mode(), s.initial_mode())) << "the terminal mode is restored";
  const std::string tail = s.screen().substr(s.screen().rfind("\x1b[?1049l"));
  EXPECT_NE(tail.find("episode 1/2  seed 3  return"), std::string::npos) << tail;
  EXPECT_NE(tail.find("(quit: kept as played)"), std::string::npos) << tail;
  EXPECT_NE(tail.find("wrote " + out + ": 2 episodes"), std::string::npos) << tail;

  const Demonstrations d = read_demonstrations(out);
  EXPECT_EQ(d.teacher, "human");
  ASSERT_EQ(d.episodes.size(), 2u);
  EXPECT_EQ(d.episodes[0].seed, 3u);
  EXPECT_EQ(d.episodes[1].seed, 4u);
  const auto& first = d.episodes[0].actions;
  const auto& second = d.episodes[1].actions;
  ASSERT_EQ(first.size(), 60u);                       // finished at --steps
  EXPECT_EQ(first.back(), std::vector<double>{1.0});  // still right at the end
  EXPECT_GT(second.size(), 0u);
  EXPECT_LT(second.size(), 60u);  // quit during it
  EXPECT_EQ(second.back(), std::vector<double>{-1.0});
  for (const auto* ep : {&first, &second})
    for (const auto& a : *ep) EXPECT_TRUE(a[0] == -1.0 || a[0] == 0.0 || a[0] == 1.0);
  expect_replays(d);
}

TEST(PlayCli, ASignalSavesThePlayedStepsAndRestoresTheTerminal) {
  TempDir dir;
  const std::string out = dir.file("human.jsonl");
  PlaySession s({"play", "bounce", "--fps", "40", "--out", out}, dir.file("err"));
  ASSERT_TRUE(s.wait_for("press space"));
  s.type(" ");
  ASSERT_TRUE(s.wait_for("step 5/2000"));
  s.signal(SIGTERM);
  EXPECT_EQ(s.finish(), 0) << slurp(dir.file("err"));
  EXPECT_TRUE(same_mode(s.mode(), s.initial_mode()));
  const Demonstrations d = read_demonstrations(out);
  ASSERT_EQ(d.episodes.size(), 1u);
  EXPECT_GE(d.episodes[0].actions.size(), 5u);
  expect_replays(d);
}

TEST(PlayCli, WithoutATerminalItIsAnError) {
  TempDir dir;
  expect_one_line_error(run({"play", "bounce", "--out", dir.file("p.jsonl")}),
                        "play needs a terminal: standard input is not a terminal");
  EXPECT_FALSE(fs::exists(dir.file("p.jsonl")));
}

// ---- video

struct GifInfo {
  int width = 0, height = 0, frames = 0;
};
GifInfo read_gif(const std::string& path) {
  int err = 0;
  GifFileType* gif = DGifOpenFileName(path.c_str(), &err);
  if (!gif) return {};
  GifInfo info;
  if (DGifSlurp(gif) == GIF_OK) info = {gif->SWidth, gif->SHeight, gif->ImageCount};
  DGifCloseFile(gif, &err);
  return info;
}

// Two tiny trained runs, each trained on first use and then shared by the tests of this
// process (ctest runs every test in its own process, so each test trains only what it uses):
// Pendulum-v1 from state (the quick preset) and acrobot from pixels (the conv torso on a
// 4-frame stack).
class VideoCli : public ::testing::Test {
 protected:
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string file(const std::string& name) {
    if (!dir_) dir_ = new TempDir;
    return dir_->file(name);
  }
  static std::string run_dir(const std::string& kind) {
    const std::string dir = file(kind);
    if (fs::exists(dir + "/model.pt")) return dir;
    const std::vector<std::string> args = kind == "state"
                                              ? std::vector<std::string>{"train",
                                                                         "--preset",
                                                                         "quick",
                                                                         "--set",
                                                                         "run.iterations=300",
                                                                         "--set",
                                                                         "run.eval_every=100",
                                                                         "--set",
                                                                         "run.eval_steps=50",
                                                                         "--set",
                                                                         "agent.warmup=100",
                                                                         "--out",
                                                                         dir}
                                              : std::vector<std::string>{"train",
                                                                         "--preset",
                                                                         "acrobot-pixels",
                                                                         "--set",
                                                                         "run.iterations=40",
                                                                         "--set",
                                                                         "run.eval_every=40",
                                                                         "--set",
                                                                         "run.eval_steps=10",
                                                                         "--set",
                                                                         "agent.warmup=32",
                                                                         "--out",
                                                                         dir};
    const Result r = run(args);
    EXPECT_EQ(r.status, 0) << describe(r);
    return dir;
  }
  static TempDir* dir_;
};
TempDir* VideoCli::dir_ = nullptr;

TEST_F(VideoCli, AGreedyEpisodeOfATrainedRunAsAGifThatIsNeverOverwrittenUnasked) {
  const std::string runs = run_dir("state");
  const std::string gif = file("videos/pendulum.gif");  // the folder is created
  Result r = run({"video", "--run", runs, "--out", gif, "--steps", "30", "--seed", "2"});
  ASSERT_EQ(r.status, 0) << describe(r);
  EXPECT_NE(r.out.find("31 frames 336x336"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("greedy in pendulum, seed 2, 30 steps"), std::string::npos) << r.out;
  GifInfo g = read_gif(gif);
  EXPECT_EQ(g.width, 336);
  EXPECT_EQ(g.height, 336);
  EXPECT_EQ(g.frames, 31);

  // Existing output refused and untouched; no run, a run without its model, bad flags:
  // one-line errors, no file.
  const std::string before = slurp(gif);
  const std::string none = file("none.gif");
  fs::create_directories(file("nomodel"));
  fs::copy_file(runs + "/config.toml", file("nomodel/config.toml"));
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"video", "--run", runs, "--out", gif, "--steps", "5"},
       "already exists (use --force to overwrite it)"},
      {{"video", "--run", file("missing"), "--out", none},
       "run directory '" + file("missing") + "' does not exist"},
      {{"video", "--run", file("nomodel"), "--out", none}, "no model.pt in run directory"},
      {{"video", "--run", runs, "--out", none, "--steps", "0"}, "--steps: 0 is outside"},
      {{"video", "--run", runs, "--out", none, "--view", "color"}, "--view"},
      {{"video", "--out", none}, "--run is required"},
  };
  const auto results = run_all(bad);
  for (std::size_t i = 0; i < bad.size(); ++i) expect_one_line_error(results[i], bad[i].second);
  EXPECT_EQ(slurp(gif), before);
  EXPECT_FALSE(fs::exists(none));

  // --force replaces it (the gray view here: the 84x84 observation scaled 4x).
  r = run({"video", "--run", runs, "--out", gif, "--steps", "5", "--view", "gray", "--force"});
  ASSERT_EQ(r.status, 0) << describe(r);
  g = read_gif(gif);
  EXPECT_EQ(g.frames, 6);
  EXPECT_EQ(g.width, 336);
}

// The video's greedy episode is the one `cdacn eval` measures: same observations (for pixels,
// the frame stack stepped along), same actions, so the same rewards: video's total reward over
// N steps / N equals eval's average reward per step over N steps from the same seed.
double total_reward_of(const std::string& video_out) {
  const auto at = video_out.find("total reward ");
  return at == std::string::npos ? NAN : std::stod(video_out.substr(at + 13));
}

TEST_F(VideoCli, TheVideoPlaysTheEpisodeEvalMeasuresForStateAndPixels) {
  for (const std::string kind : {"state", "pixels"}) {
    const std::vector<std::pair<std::vector<std::string>, std::string>> both = {
        {{"video", "--run", run_dir(kind), "--out", file(kind + ".gif"), "--steps", "25", "--seed",
          "3"},
         ""},
        {{"eval", "--run", run_dir(kind), "--steps", "25", "--seed", "3"}, ""}};
    const auto r = run_all(both);
    ASSERT_EQ(r[0].status, 0) << describe(r[0]);
    ASSERT_EQ(r[1].status, 0) << describe(r[1]);
    EXPECT_NE(r[0].out.find("(" + kind + ") greedy"), std::string::npos) << r[0].out;
    const double avg = nlohmann::json::parse(r[1].out)["avg_reward"].get<double>();
    EXPECT_NEAR(total_reward_of(r[0].out) / 25.0, avg, 1e-12 * std::abs(avg))
        << kind << "\n"
        << r[0].out << r[1].out;
    EXPECT_EQ(read_gif(file(kind + ".gif")).frames, 26);
  }
}

}  // namespace
}  // namespace cdacn::teach
