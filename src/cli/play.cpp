// cdacn play: a person as the teacher. The environment runs in the terminal at a fixed step
// rate (raw keyboard input through termios, the colour frame drawn with ANSI colours and
// half blocks); every episode played is written to a demonstrations file (teacher "human").
// The game logic (keys, actions, drawing) is in src/teach/terminal_game.hpp; this file is only
// the terminal: raw mode, timing, signals, and putting the terminal back whatever happens.
#include <poll.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/error.hpp"
#include "teach/demonstrations.hpp"
#include "teach/teacher.hpp"
#include "teach/terminal_game.hpp"

namespace cdacn::cli {

namespace {

using Clock = std::chrono::steady_clock;

struct PlayOptions {
  std::string env;
  std::vector<std::string> set;
  std::string seed = "0";
  std::string episodes = "1";
  std::string out;
  std::string fps = "25";
  std::string hold = "0.1";
  std::string steps;  // empty: the env's time limit
  bool force = false;
};

// ---- The terminal, restored on every way out: normal return, exception (destructor),
// SIGINT/SIGTERM/SIGHUP (a flag the loop polls, then the normal way out) and crashes
// (SIGSEGV/SIGABRT/SIGBUS/SIGFPE: restored in the handler, then the default action).

volatile std::sig_atomic_t g_stop_signal = 0;
termios g_saved_termios;
volatile std::sig_atomic_t g_raw_active = 0;
constexpr char kLeaveScreen[] = "\x1b[0m\x1b[?25h\x1b[?1049l";
constexpr int kStopSignals[] = {SIGINT, SIGTERM, SIGHUP};
constexpr int kCrashSignals[] = {SIGSEGV, SIGABRT, SIGBUS, SIGFPE};

void on_stop_signal(int sig) { g_stop_signal = sig; }

void on_crash_signal(int sig) {
  if (g_raw_active) {  // async-signal-safe calls only
    tcsetattr(STDIN_FILENO, TCSANOW, &g_saved_termios);
    [[maybe_unused]] auto n = write(STDOUT_FILENO, kLeaveScreen, sizeof kLeaveScreen - 1);
  }
  signal(sig, SIG_DFL);
  raise(sig);
}

class RawTerminal {
 public:
  RawTerminal() {
    if (tcgetattr(STDIN_FILENO, &g_saved_termios) != 0)
      throw Error(std::string("cannot read the terminal settings: ") + std::strerror(errno));
    termios raw = g_saved_termios;
    // No line buffering, no echo, Ctrl-C/Ctrl-Z/Ctrl-S arrive as bytes (the game quits on
    // Ctrl-C itself, after saving), no CR->NL translation; reads never block.
    raw.c_lflag &= ~static_cast<tcflag_t>(ICANON | ECHO | ISIG | IEXTEN);
    raw.c_iflag &= ~static_cast<tcflag_t>(IXON | ICRNL);
    raw.c_cc[VMIN] = 0;
    raw.c_cc[VTIME] = 0;
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;  // no SA_RESTART: poll() returns at once
    sigemptyset(&sa.sa_mask);
    for (std::size_t i = 0; i < std::size(kStopSignals); ++i)
      sigaction(kStopSignals[i], &sa, &old_stop_[i]);
    sa.sa_handler = on_crash_signal;
    for (std::size_t i = 0; i < std::size(kCrashSignals); ++i)
      sigaction(kCrashSignals[i], &sa, &old_crash_[i]);
    g_raw_active = 1;
    if (tcsetattr(STDIN_FILENO, TCSANOW, &raw) != 0) {
      restore();
      throw Error(std::string("cannot put the terminal in raw mode: ") + std::strerror(errno));
    }
    put("\x1b[?1049h\x1b[?25l\x1b[2J");  // alternate screen, hide the cursor, clear
  }
  ~RawTerminal() { restore(); }
  RawTerminal(const RawTerminal&) = delete;
  RawTerminal& operator=(const RawTerminal&) = delete;

  void restore() {
    if (!g_raw_active) return;
    put(kLeaveScreen);
    tcsetattr(STDIN_FILENO, TCSANOW, &g_saved_termios);
    g_raw_active = 0;
    for (std::size_t i = 0; i < std::size(kStopSignals); ++i)
      sigaction(kStopSignals[i], &old_stop_[i], nullptr);
    for (std::size_t i = 0; i < std::size(kCrashSignals); ++i)
      sigaction(kCrashSignals[i], &old_crash_[i], nullptr);
  }

  // Writes everything (a frame is one write, so it appears at once).
  static void put(const std::string& s) {
    std::size_t done = 0;
    while (done < s.size()) {
      const ssize_t n = write(STDOUT_FILENO, s.data() + done, s.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return;  // the terminal went away; the loop notices on input
      done += static_cast<std::size_t>(n);
    }
  }

  // Columns and rows (80 x 24 if the terminal does not say).
  static std::pair<int, int> size() {
    winsize ws{};
    if (ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 0 && ws.ws_row > 0)
      return {ws.ws_col, ws.ws_row};
    return {80, 24};
  }

 private:
  struct sigaction old_stop_[std::size(kStopSignals)]{};
  struct sigaction old_crash_[std::size(kCrashSignals)]{};
};

// Keys typed until `deadline` (false if the terminal closed or a stop signal came).
bool read_keys_until(Clock::time_point deadline, teach::KeyParser& parser,
                     std::vector<teach::Key>& keys) {
  char buf[256];
  while (!g_stop_signal) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    pollfd p{STDIN_FILENO, POLLIN, 0};
    const int ready = poll(&p, 1, static_cast<int>(std::max<std::int64_t>(0, left.count())));
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) return false;
    if (ready > 0) {
      if (p.revents & (POLLHUP | POLLERR | POLLNVAL)) return false;
      const ssize_t n = read(STDIN_FILENO, buf, sizeof buf);
      if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      if (n <= 0) return false;
      for (teach::Key k : parser.feed({buf, static_cast<std::size_t>(n)})) keys.push_back(k);
      continue;  // more may be waiting; the deadline decides when to step
    }
    if (Clock::now() >= deadline) return true;
  }
  return false;
}

bool has(const std::vector<teach::Key>& keys, teach::Key k) {
  return std::find(keys.begin(), keys.end(), k) != keys.end();
}

std::string episode_summary(const teach::DemoEpisode& ep, std::int64_t k, std::int64_t n,
                            bool finished) {
  char line[200];
  std::snprintf(line, sizeof line, "episode %lld/%lld  seed %llu  return %10.4f  %lld steps%s",
                static_cast<long long>(k), static_cast<long long>(n),
                static_cast<unsigned long long>(ep.seed), ep.total_reward,
                static_cast<long long>(ep.actions.size()),
                finished ? "" : " (quit: kept as played)");
  return line;
}

// The numbers the options give, checked.
struct PlaySettings {
  std::uint64_t seed = 0;
  std::int64_t episodes = 1, steps = 0;
  double fps = 25, hold = 0.1;
};

PlaySettings settings_of(const PlayOptions& o, const EnvOptions& eo, const env::EnvSpec& spec) {
  if (spec.action_dim != 1)
    throw Error("play drives one action with the keyboard; " + spec.name + " takes " +
                std::to_string(spec.action_dim));
  PlaySettings s;
  s.seed = eo.seed_value();
  s.episodes = parse_integer(o.episodes, "--episodes", 1, 10'000);
  s.fps = parse_real(o.fps, "--fps");
  if (s.fps < 1 || s.fps > 1000) throw Error("--fps: " + o.fps + " is outside [1, 1000]");
  s.hold = parse_real(o.hold, "--hold");
  if (s.hold < 0 || s.hold > 10) throw Error("--hold: " + o.hold + " is outside [0, 10] seconds");
  if (o.steps.empty() && spec.max_episode_steps <= 0)
    throw Error(spec.name + " has no time limit: give --steps");
  s.steps =
      o.steps.empty() ? spec.max_episode_steps : parse_integer(o.steps, "--steps", 1, 100'000'000);
  return s;
}

// The episodes played in the terminal, recorded as demonstrations (teacher "human").
class Game {
 public:
  Game(env::Env& env, const PlaySettings& s, std::string out)
      : env_(env),
        spec_(env.spec()),
        s_(s),
        out_(std::move(out)),
        demos_(teach::demonstrations_for(env, "human")),
        recorder_(env, s.steps),
        controls_(teach::hold_steps_for(s.hold, s.fps)) {}

  // Plays until the episodes are done or the player quits (a key, Ctrl-C, a stop signal, the
  // terminal closing); the terminal is restored however it ends.
  void play() {
    const auto period =
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / s_.fps));
    recorder_.begin(s_.seed);
    g_stop_signal = 0;
    RawTerminal terminal;
    teach::CellLayout shown{};
    auto next_tick = Clock::now();
    while (!quit_) {
      draw(shown);  // what the env shows now; then the keys of the coming step
      next_tick += period;
      const auto now = Clock::now();
      if (next_tick < now - period) next_tick = now;  // fell behind (suspended): no catch-up burst
      std::vector<teach::Key> keys;
      if (!read_keys_until(next_tick, parser_, keys) || has(keys, teach::Key::Quit)) {
        quit_ = true;
        break;
      }
      if (waiting_) {
        if (keys.empty()) continue;
        waiting_ = false;  // the starting key is not an action
        controls_.clear();
        next_tick = Clock::now();
        continue;
      }
      action_ = controls_.next(keys);
      const double a[1] = {action_};
      recorder_.step(a);
      if (!recorder_.running() && !next_episode()) break;
    }
    terminal.restore();
  }

  // Quit during an episode: what was played is still a valid demonstration (every step a
  // real transition), so it is kept.
  void keep_unfinished() {
    if (!quit_ || !recorder_.running() || recorder_.current().actions.empty()) return;
    demos_.episodes.push_back(recorder_.current());
    summary_.push_back(episode_summary(recorder_.current(), episode_ + 1, s_.episodes, false));
    save();
  }

  void report(std::ostream& out) const {
    for (const auto& line : summary_) out << line << "\n";
    if (out_.empty())
      out << "not recorded (no --out)\n";
    else if (demos_.episodes.empty())
      out << "no step played: " << out_ << " not written\n";
    else
      out << "wrote " << out_ << ": " << demos_.episodes.size() << " episodes, "
          << teach::total_steps(demos_) << " steps (" << spec_.name << ", human teacher)\n";
  }

 private:
  void draw(teach::CellLayout& shown) {
    const auto [cols, rows] = RawTerminal::size();
    const teach::CellLayout layout =
        teach::fit_frame(spec_.rgb_width, spec_.rgb_height, cols, rows - 1, 4);
    std::string screen =
        (layout.stride != shown.stride || layout.cols != shown.cols) ? "\x1b[2J" : "";
    shown = layout;
    teach::HudInfo hud{spec_.name,
                       episode_ + 1,
                       s_.episodes,
                       recorder_.current().seed,
                       static_cast<std::int64_t>(recorder_.current().actions.size()),
                       s_.steps,
                       recorder_.current().total_reward,
                       action_,
                       waiting_};
    std::string status = teach::hud_line(hud);
    if (static_cast<int>(status.size()) > cols) status.resize(static_cast<std::size_t>(cols));
    screen += "\x1b[1;1H\x1b[0m" + status + "\x1b[K";
    screen += teach::frame_to_ansi(env_.render_rgb(), layout, 2);
    RawTerminal::put(screen);
  }

  // The episode just finished is kept and saved; then the next begins (false after the last).
  bool next_episode() {
    demos_.episodes.push_back(recorder_.current());
    summary_.push_back(episode_summary(recorder_.current(), episode_ + 1, s_.episodes, true));
    save();
    if (++episode_ == s_.episodes) return false;
    recorder_.begin(s_.seed + static_cast<std::uint64_t>(episode_));
    waiting_ = true;
    action_ = 0;
    return true;
  }

  // Rewritten (atomically) after every finished episode, so a crash loses at most the one
  // being played.
  void save() {
    if (!out_.empty() && !demos_.episodes.empty())
      teach::write_demonstrations(demos_, out_, /*force=*/true);
  }

  env::Env& env_;
  const env::EnvSpec& spec_;
  const PlaySettings s_;
  const std::string out_;
  teach::Demonstrations demos_;
  std::vector<std::string> summary_;
  teach::EpisodeRecorder recorder_;
  teach::PaddleControls controls_;
  teach::KeyParser parser_;
  std::int64_t episode_ = 0;  // 0-based index of the episode being played
  bool waiting_ = true, quit_ = false;
  double action_ = 0;
};

int run(const PlayOptions& o) {
  if (!isatty(STDIN_FILENO)) throw Error("play needs a terminal: standard input is not a terminal");
  if (!isatty(STDOUT_FILENO))
    throw Error("play needs a terminal: standard output is not a terminal");
  EnvOptions eo{o.env, o.set, o.seed};
  const auto env = eo.make();
  const PlaySettings s = settings_of(o, eo, env->spec());
  if (!o.out.empty()) prepare_output_file(o.out, o.force);
  Game game(*env, s, o.out);
  game.play();
  game.keep_unfinished();
  game.report(std::cout);
  return kExitOk;
}

}  // namespace

void add_play_command(CLI::App& app, int& status) {
  auto o = std::make_shared<PlayOptions>();
  auto* cmd = app.add_subcommand(
      "play", "play an environment in the terminal (left/right or a/d), recording a teacher");
  cmd->add_option("env", o->env, "environment with a one-dimensional action, e.g. bounce")
      ->type_name("ENV")
      ->required();
  cmd->add_option("--set", o->set, "override an environment setting (repeatable)")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
  cmd->add_option("--seed", o->seed, "seed of the first episode; then S+1, ... (default 0)")
      ->type_name("S");
  cmd->add_option("--episodes", o->episodes, "episodes to play (default 1)")->type_name("N");
  cmd->add_option("--out", o->out, "write the episodes as a demonstrations file (teacher human)")
      ->type_name("FILE");
  cmd->add_option("--fps", o->fps, "steps per second (default 25)")->type_name("RATE");
  cmd->add_option("--hold", o->hold,
                  "seconds a key press keeps the paddle moving (default 0.1; 0: until space or "
                  "the other direction)")
      ->type_name("SECONDS");
  cmd->add_option("--steps", o->steps,
                  "at most this many steps per episode (default: the time limit)")
      ->type_name("MAX");
  cmd->add_flag("--force", o->force, "overwrite an existing output file");
  cmd->callback([o, &status] { status = run(*o); });
}

}  // namespace cdacn::cli
