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
#include "teach/terminal_game.hpp"
#include "teach/teacher.hpp"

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
    struct sigaction sa{};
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
  struct sigaction old_stop_[std::size(kStopSignals)] {};
  struct sigaction old_crash_[std::size(kCrashSignals)] {};
};

// Keys typed until `deadline` (false if the terminal closed or a stop signal came).
bool read_keys_until(Clock::time_point deadline, teach::KeyParser& parser,
                     std::vector<teach::Key>& keys) {
  char buf[256];
  while (!g_stop_signal) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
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
                static_cast<long long>(ep.actions.size()), finished ? "" : " (quit: kept as played)");
  return line;
}

int run(const PlayOptions& o) {
  if (!isatty(STDIN_FILENO))
    throw Error("play needs a terminal: standard input is not a terminal");
  if (!isatty(STDOUT_FILENO))
    throw Error("play needs a terminal: standard output is not a terminal");
  EnvOptions eo{o.env, o.set, o.seed};
  const auto env = eo.make();
  const env::EnvSpec& spec = env->spec();
  if (spec.action_dim != 1)
    throw Error("play drives one action with the keyboard; " + spec.name + " takes " +
                std::to_string(spec.action_dim));
  const std::uint64_t seed = eo.seed_value();
  const std::int64_t episodes = parse_integer(o.episodes, "--episodes", 1, 10'000);
  const double fps = parse_real(o.fps, "--fps");
  if (fps < 1 || fps > 1000) throw Error("--fps: " + o.fps + " is outside [1, 1000]");
  const double hold = parse_real(o.hold, "--hold");
  if (hold < 0 || hold > 10) throw Error("--hold: " + o.hold + " is outside [0, 10] seconds");
  if (o.steps.empty() && spec.max_episode_steps <= 0)
    throw Error(spec.name + " has no time limit: give --steps");
  const std::int64_t steps = o.steps.empty() ? spec.max_episode_steps
                                             : parse_integer(o.steps, "--steps", 1, 100'000'000);
  if (!o.out.empty()) prepare_output_file(o.out, o.force);

  teach::Demonstrations demos = teach::demonstrations_for(*env, "human");
  // Rewritten (atomically) after every finished episode, so a crash loses at most the one
  // being played.
  auto save = [&] {
    if (!o.out.empty() && !demos.episodes.empty())
      teach::write_demonstrations(demos, o.out, /*force=*/true);
  };
  std::vector<std::string> summary;
  teach::EpisodeRecorder recorder(*env, steps);
  teach::PaddleControls controls(teach::hold_steps_for(hold, fps));
  teach::KeyParser parser;
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / fps));

  std::int64_t episode = 0;  // 0-based index of the episode being played
  recorder.begin(seed);
  bool waiting = true, quit = false;
  double action = 0;
  g_stop_signal = 0;
  {
    RawTerminal terminal;
    teach::CellLayout shown{};
    auto next_tick = Clock::now();
    while (!quit) {
      // Draw what the env shows now, then collect the keys of the coming step.
      const auto [cols, rows] = RawTerminal::size();
      const teach::CellLayout layout =
          teach::fit_frame(spec.rgb_width, spec.rgb_height, cols, rows - 1, 4);
      std::string screen = (layout.stride != shown.stride || layout.cols != shown.cols)
                               ? "\x1b[2J" : "";
      shown = layout;
      teach::HudInfo hud{spec.name, episode + 1, episodes, recorder.current().seed,
                         static_cast<std::int64_t>(recorder.current().actions.size()), steps,
                         recorder.current().total_reward, action, waiting};
      std::string status = teach::hud_line(hud);
      if (static_cast<int>(status.size()) > cols) status.resize(static_cast<std::size_t>(cols));
      screen += "\x1b[1;1H\x1b[0m" + status + "\x1b[K";
      screen += teach::frame_to_ansi(env->render_rgb(), layout, 2);
      RawTerminal::put(screen);

      next_tick += period;
      const auto now = Clock::now();
      if (next_tick < now - period) next_tick = now;  // fell behind (suspended): no catch-up burst
      std::vector<teach::Key> keys;
      if (!read_keys_until(next_tick, parser, keys) || has(keys, teach::Key::Quit)) {
        quit = true;
        break;
      }
      if (waiting) {
        if (keys.empty()) continue;
        waiting = false;  // the starting key is not an action
        controls.clear();
        next_tick = Clock::now();
        continue;
      }
      action = controls.next(keys);
      const double a[1] = {action};
      recorder.step(a);
      if (recorder.running()) continue;
      demos.episodes.push_back(recorder.current());
      summary.push_back(episode_summary(recorder.current(), episode + 1, episodes, true));
      save();
      if (++episode == episodes) break;
      recorder.begin(seed + static_cast<std::uint64_t>(episode));
      waiting = true;
      action = 0;
    }
    terminal.restore();
  }
  // Quit during an episode: what was played is still a valid demonstration (every step a
  // real transition), so it is kept.
  if (quit && recorder.running() && !recorder.current().actions.empty()) {
    demos.episodes.push_back(recorder.current());
    summary.push_back(episode_summary(recorder.current(), episode + 1, episodes, false));
    save();
  }
  for (const auto& line : summary) std::cout << line << "\n";
  if (o.out.empty())
    std::cout << "not recorded (no --out)\n";
  else if (demos.episodes.empty())
    std::cout << "no step played: " << o.out << " not written\n";
  else
    std::cout << "wrote " << o.out << ": " << demos.episodes.size() << " episodes, "
              << teach::total_steps(demos) << " steps (" << spec.name << ", human teacher)\n";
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
  cmd->add_option("--steps", o->steps, "at most this many steps per episode (default: the time limit)")
      ->type_name("MAX");
  cmd->add_flag("--force", o->force, "overwrite an existing output file");
  cmd->callback([o, &status] { status = run(*o); });
}

}  // namespace cdacn::cli
