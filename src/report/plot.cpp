#include "report/plot.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "core/error.hpp"

extern char** environ;

namespace cdacn::report {

namespace fs = std::filesystem;

namespace {

// Fixed colours per rule, so a rule looks the same in the consolidated and separate figures.
std::string rule_colour(agent::ActorRule rule) {
  switch (rule) {
    case agent::ActorRule::Sample: return "#1f77b4";
    case agent::ActorRule::TemporalDifference: return "#d62728";
    case agent::ActorRule::Gradient: return "#2ca02c";
    case agent::ActorRule::Hybrid: return "#9467bd";
  }
  return "#8c564b";
}

const std::vector<std::string> kReferenceColours = {"#000000", "#ff7f0e", "#7f7f7f", "#8c564b",
                                                    "#17becf", "#bcbd22"};

// A gnuplot single-quoted string ('' stands for a quote inside).
std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("''") : std::string(1, c);
  return q + "'";
}

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

std::string seeds_label(const VariantSummary& s) {
  const int n = s.seeds_used();
  return s.name + (n == 1 ? " (1 seed)" : " (" + std::to_string(n) + " seeds)");
}

// The plot command of one panel: bands first (so every line is drawn over every band).
// Columns: reward 2-4, Q 5-7 (mean, lower, upper).
std::string panel(const Figure& f, int mean_column) {
  std::vector<std::string> bands, lines;
  std::size_t reference = 0;
  for (const VariantSummary* s : f.lines) {
    // A thesis variant (not a reference) always has a parsed variant.
    const bool is_reference = architecture_of(s->variant) == Architecture::Reference;
    const std::string colour = is_reference
                                   ? kReferenceColours[reference++ % kReferenceColours.size()]
                                   : rule_colour(s->variant->rule);
    const std::string file = quote(data_file(*s).string());
    const std::string lc = " lc rgb '" + colour + "'";
    if (s->seeds_used() > 1)
      bands.push_back(file + " using 1:" + std::to_string(mean_column + 1) + ":" +
                      std::to_string(mean_column + 2) + " with filledcurves fs transparent solid " +
                      (is_reference ? "0.12" : "0.2") + " noborder" + lc + " notitle");
    // One evaluation makes no line: show it as a point.
    const std::string style = s->iterations.size() > 1 ? "lines" : "points pt 7 ps 1.2";
    lines.push_back(file + " using 1:" + std::to_string(mean_column) + " with " + style + " lw " +
                    (is_reference ? "2 dt 2" : s->variant->summed ? "2 dt 3" : "2") + lc +
                    " title " + quote(seeds_label(*s)));
  }
  std::string cmd = "plot \\\n";
  bands.insert(bands.end(), lines.begin(), lines.end());
  for (std::size_t i = 0; i < bands.size(); ++i)
    cmd += "  " + bands[i] + (i + 1 < bands.size() ? ", \\\n" : "\n");
  return cmd;
}

}  // namespace

std::vector<Figure> plan_figures(const std::vector<VariantSummary>& summaries) {
  std::vector<Figure> figures;
  std::vector<std::string> groups;
  for (const auto& s : summaries)
    if (groups.empty() || groups.back() != s.group) groups.push_back(s.group);
  for (const std::string& group : groups) {
    std::vector<const VariantSummary*> references;
    for (const auto& s : summaries)
      if (s.group == group && architecture_of(s.variant) == Architecture::Reference)
        references.push_back(&s);
    bool any = false;
    for (Architecture a : {Architecture::Consolidated, Architecture::Separate}) {
      Figure f{group, a, group + "-" + architecture_name(a),
               group + ": " +
                   (a == Architecture::Consolidated ? "consolidated networks (C-DACN)"
                                                    : "separate actor and critic networks (DACN)"),
               {}};
      for (const auto& s : summaries)
        if (s.group == group && architecture_of(s.variant) == a) f.lines.push_back(&s);
      if (f.lines.empty()) continue;
      any = true;
      f.lines.insert(f.lines.end(), references.begin(), references.end());
      figures.push_back(std::move(f));
    }
    if (!any)
      figures.push_back(Figure{group, Architecture::Reference, group + "-reference",
                               group + ": reference algorithms", references});
  }
  return figures;
}

fs::path data_file(const VariantSummary& s) {
  return fs::path("data") / s.group / (s.name + ".dat");
}

std::string data_text(const VariantSummary& s) {
  std::string seeds;
  for (const auto& seed : s.seeds) seeds += " " + seed;
  std::string t = "# cdacn report: " + s.group + "/" + s.name + ", " +
                  std::to_string(s.seeds_used()) + " seed(s):" + seeds + "\n" +
                  "# mean over seeds and its 95% confidence interval (Student's t); "
                  "lower = upper = mean with one seed\n"
                  "# iteration reward_mean reward_lower reward_upper q_mean q_lower q_upper\n";
  for (std::size_t k = 0; k < s.iterations.size(); ++k) {
    const Estimate& r = s.reward[k];
    const Estimate& q = s.q[k];
    t += std::to_string(s.iterations[k]) + " " + num(r.mean) + " " + num(r.lower()) + " " +
         num(r.upper()) + " " + num(q.mean) + " " + num(q.lower()) + " " + num(q.upper()) + "\n";
  }
  return t;
}

std::string gnuplot_script(const Figure& f) {
  const std::string png = f.stem + ".png";
  std::string g;
  g += "# " + f.title + " (made by cdacn report; see docs/report.md)\n";
  g += "# Draw again from this folder: gnuplot " + f.stem + ".gp\n";
  // pngcairo draws antialiased lines and transparent bands; plain png (libgd) is the fallback.
  g += "if (strstrt(GPVAL_TERMINALS, ' pngcairo ') > 0) {\n"
       "  set terminal pngcairo size 1650,600 font 'sans,11' noenhanced\n"
       "} else {\n"
       "  set terminal png truecolor size 1650,600 noenhanced\n"
       "}\n";
  g += "set output " + quote(png) + "\n";
  bool one_seed = false;
  for (const VariantSummary* s : f.lines) one_seed = one_seed || s->seeds_used() == 1;
  // Two panels on one grid with room on the right for one legend, shared by both.
  g += "set multiplot layout 1,2 margins 0.06,0.80,0.12,0.86 spacing 0.08,0 title " +
       quote(f.title + ". Lines: mean over seeds; shaded: 95% confidence interval of the mean" +
             (one_seed ? " (none with 1 seed)" : "")) +
       " font ',13'\n";
  g += "set grid\n"
       "set border 3\n"
       "set tics nomirror\n"
       "set xlabel 'iteration'\n"
       "set format x '%.0s%c'\n"
       "set xrange [0:*]\n";
  g += "unset key\n"
       "set title 'average reward per step (greedy evaluation)'\n"
       "set ylabel 'average reward per step'\n";
  g += panel(f, 2);
  g += "set key at screen 0.815, 0.86 left top vertical Left reverse samplen 3 spacing 1.3\n"
       "set title 'average Q(s, pi(s)) over the evaluation'\n"
       "set ylabel 'average Q'\n";
  g += panel(f, 5);
  g += "unset multiplot\n"
       "unset output\n";
  return g;
}

fs::path find_gnuplot(const std::string& program) {
  const auto executable = [](const fs::path& p) {
    std::error_code ec;
    return fs::is_regular_file(p, ec) && access(p.c_str(), X_OK) == 0;
  };
  const std::string install = " (install Debian's gnuplot-nox: apt-get install gnuplot-nox)";
  if (program.find('/') != std::string::npos) {
    if (executable(program)) return program;
    throw Error("gnuplot '" + program + "' not found or not executable" + install);
  }
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "";
  std::size_t start = 0;
  while (start <= dirs.size()) {
    const std::size_t colon = dirs.find(':', start);
    const std::string dir = dirs.substr(start, colon == std::string::npos ? colon : colon - start);
    if (!dir.empty() && executable(fs::path(dir) / program)) return fs::path(dir) / program;
    if (colon == std::string::npos) break;
    start = colon + 1;
  }
  throw Error("'" + program + "' not found in PATH: the report draws its figures with gnuplot" +
              install);
}

void run_gnuplot(const fs::path& gnuplot, const fs::path& dir, const std::string& script,
                 std::vector<std::string>& notes, double timeout_seconds) {
  int pipe_fd[2];
  if (pipe(pipe_fd) != 0) throw Error(std::string("cannot run gnuplot: ") + std::strerror(errno));
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addchdir_np(&fa, dir.c_str());
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_adddup2(&fa, pipe_fd[1], 2);
  posix_spawn_file_actions_addclose(&fa, pipe_fd[0]);
  posix_spawn_file_actions_addclose(&fa, pipe_fd[1]);
  std::string program = gnuplot.string(), arg = script;
  char* argv[] = {program.data(), arg.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, program.c_str(), &fa, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  close(pipe_fd[1]);
  if (rc != 0) {
    close(pipe_fd[0]);
    throw Error("cannot run '" + program + "': " + std::strerror(rc));
  }
  // Reads what gnuplot says until it closes stderr (it exits), or the time limit passes.
  // (Something gnuplot started and left running with our pipe as its stderr is not waited
  // for past the limit either.)
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                            std::chrono::duration<double>(timeout_seconds));
  std::string err;
  char buf[4096];
  bool timed_out = false;
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{pipe_fd[0], POLLIN, 0};
    const int ready = poll(&p, 1, static_cast<int>(std::min<long long>(left.count() + 1, 60'000)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) break;
    if (ready == 0) continue;  // the deadline is checked at the top
    const ssize_t n = read(pipe_fd[0], buf, sizeof buf);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;  // EOF: gnuplot (and all that shared its stderr) ended
    err.append(buf, static_cast<std::size_t>(n));
  }
  close(pipe_fd[0]);
  // Then waits for it to exit, within the same limit (it may close stderr and go on).
  int status = 0;
  bool reaped = false;
  while (!timed_out) {
    const pid_t r = waitpid(pid, &status, WNOHANG);
    if (r == pid) {
      reaped = true;
      break;
    }
    if (r < 0 && errno != EINTR) break;
    if (std::chrono::steady_clock::now() >= deadline) timed_out = true;
    else std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  // gnuplot stays in our process group, so Ctrl-C reaches it too.
  if (timed_out) kill(pid, SIGKILL);
  while (!reaped && waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out) {
    const std::string figure = fs::path(script).stem().string();
    char seconds[32];
    std::snprintf(seconds, sizeof seconds, "%g", timeout_seconds);
    throw Error("gnuplot did not finish figure '" + figure + "' (" + (dir / script).string() +
                ") within " + seconds + " s and was killed (" + std::string(kGnuplotTimeoutVariable) +
                " sets the limit in seconds)");
  }
  // gnuplot's messages span lines (the offending command, a caret, the message): keep the
  // non-blank ones, joined.
  std::string said;
  std::size_t start = 0;
  while (start < err.size()) {
    std::size_t end = err.find('\n', start);
    if (end == std::string::npos) end = err.size();
    std::string line = err.substr(start, end - start);
    start = end + 1;
    const auto first = line.find_first_not_of(" \t^\r");
    if (first == std::string::npos) continue;
    said += (said.empty() ? "" : " | ") + line.substr(first);
  }
  const std::string where = "gnuplot on '" + (dir / script).string() + "'";
  if (!WIFEXITED(status))
    throw Error(where + " was killed by signal " + std::to_string(WTERMSIG(status)));
  if (WEXITSTATUS(status) != 0)
    throw Error(where + " failed (exit " + std::to_string(WEXITSTATUS(status)) + ")" +
                (said.empty() ? "" : ": " + said));
  if (!said.empty()) notes.push_back(where + ": " + said);
}

}  // namespace cdacn::report
