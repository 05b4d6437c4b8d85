#include "report/plot.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "core/error.hpp"
#include "core/subprocess.hpp"
#include "core/text.hpp"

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

const std::vector<std::string> kReferenceColours = {"#000000", "#ff7f0e", "#7f7f7f",
                                                    "#8c564b", "#17becf", "#bcbd22"};

// Every string from a folder name reaches gnuplot through one of these two, as data: never as
// script. (scan_grid already leaves out names with control characters; these hold even so.)
// A gnuplot string expression of single-quoted parts: backslashes, backquotes and gnuplot's
// words are literal there (a double-quoted string would run a `backquoted` command), a quote is
// the concatenated "'" (gnuplot's doubled '' fails for two quotes in a row), and a control
// character (a newline would end the command) becomes '?'.
std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s)
    q += c == '\'' ? std::string("'.\"'\".'") : std::string(1, is_control(c) ? '?' : c);
  return q + "'";
}

// A "# ..." comment line of a script or data file, newline included: control characters become
// '?', and a backslash at its end (which would continue the comment onto the next line) is
// followed by a space.
std::string comment(const std::string& s) {
  std::string line = "# ";
  for (char c : s) line += is_control(c) ? '?' : c;
  if (line.back() == '\\') line += ' ';
  return line + "\n";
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
// Columns: the metric 2-4, Q 5-7 (mean, lower, upper).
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
                    (is_reference         ? "2 dt 2"
                     : s->variant->summed ? "2 dt 3"
                                          : "2") +
                    lc + " title " + quote(seeds_label(*s)));
  }
  std::string cmd = "plot \\\n";
  bands.insert(bands.end(), lines.begin(), lines.end());
  for (std::size_t i = 0; i < bands.size(); ++i)
    cmd += "  " + bands[i] + (i + 1 < bands.size() ? ", \\\n" : "\n");
  return cmd;
}

}  // namespace

std::vector<Figure> plan_figures(const std::vector<VariantSummary>& summaries,
                                 const Metric& metric) {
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
      Figure f{group,
               a,
               group + "-" + architecture_name(a),
               group + ": " +
                   (a == Architecture::Consolidated ? "consolidated networks (C-DACN)"
                                                    : "separate actor and critic networks (DACN)"),
               {},
               metric};
      for (const auto& s : summaries)
        if (s.group == group && architecture_of(s.variant) == a) f.lines.push_back(&s);
      if (f.lines.empty()) continue;
      any = true;
      f.lines.insert(f.lines.end(), references.begin(), references.end());
      figures.push_back(std::move(f));
    }
    if (!any)
      figures.push_back(Figure{group, Architecture::Reference, group + "-reference",
                               group + ": reference algorithms", references, metric});
  }
  return figures;
}

fs::path data_file(const VariantSummary& s) {
  return fs::path("data") / s.group / (s.name + ".dat");
}

std::string data_text(const VariantSummary& s, const Metric& metric) {
  std::string seeds;
  for (const auto& seed : s.seeds) seeds += " " + seed;
  std::string t = comment("cdacn report: " + s.group + "/" + s.name + ", " +
                          std::to_string(s.seeds_used()) + " seed(s):" + seeds) +
                  "# mean over seeds and its 95% confidence interval (Student's t); "
                  "lower = upper = mean with one seed\n"
                  "# iteration " +
                  std::string(metric.data_id) + "_mean " + std::string(metric.data_id) + "_lower " +
                  std::string(metric.data_id) + "_upper q_mean q_lower q_upper\n";
  for (std::size_t k = 0; k < s.iterations.size(); ++k) {
    const Estimate& r = s.score[k];
    const Estimate& q = s.q[k];
    t += std::to_string(s.iterations[k]) + " " + num(r.mean) + " " + num(r.lower()) + " " +
         num(r.upper()) + " " + num(q.mean) + " " + num(q.lower()) + " " + num(q.upper()) + "\n";
  }
  return t;
}

std::string gnuplot_script(const Figure& f) {
  const std::string png = f.stem + ".png";
  std::string g;
  g += comment(f.title + " (made by cdacn report; see docs/report.md)");
  g += comment("Draw again from this folder: gnuplot " + f.stem + ".gp");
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
       "set title " +
       quote(std::string(f.metric.name) + " (greedy evaluation)") +
       "\n"
       "set ylabel " +
       quote(std::string(f.metric.name)) + "\n";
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

namespace {

// gnuplot's messages span lines (the offending command, a caret, the message): the non-blank
// ones, joined.
std::string joined_messages(const std::string& err) {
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
  return said;
}

}  // namespace

void run_gnuplot(const fs::path& gnuplot, const fs::path& dir, const std::string& script,
                 std::vector<std::string>& notes, double timeout_seconds) {
  // What gnuplot says goes to stderr; its stdout is not read. gnuplot stays in our process
  // group, so Ctrl-C reaches it too.
  ProgramOptions options;
  options.timeout_seconds = timeout_seconds;
  options.directory = dir;
  options.capture_output = false;
  const ProgramResult r = run_program({gnuplot.string(), script}, options);
  if (r.timed_out) {
    const std::string figure = fs::path(script).stem().string();
    char seconds[32];
    std::snprintf(seconds, sizeof seconds, "%g", timeout_seconds);
    throw Error("gnuplot did not finish figure '" + figure + "' (" + (dir / script).string() +
                ") within " + seconds + " s and was killed (" +
                std::string(kGnuplotTimeoutVariable) + " sets the limit in seconds)");
  }
  const std::string said = joined_messages(r.err);
  const std::string where = "gnuplot on '" + (dir / script).string() + "'";
  if (r.signal != 0) throw Error(where + " was killed by signal " + std::to_string(r.signal));
  if (r.exit_code != 0)
    throw Error(where + " failed (exit " + std::to_string(r.exit_code) + ")" +
                (said.empty() ? "" : ": " + said));
  if (!said.empty()) notes.push_back(where + ": " + said);
}

}  // namespace cdacn::report
