#include "grid/status.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_io.hpp"
#include "grid/backend.hpp"
#include "report/grid.hpp"
#include "train/config_file.hpp"
#include "train/train_config.hpp"

namespace cdacn::grid {

namespace {

namespace fs = std::filesystem;

struct Progress {
  std::int64_t iteration = -1;
  double avg_reward = 0;
  double rate = 0;      // iterations per second over the last two evaluations
  std::string damaged;  // why metrics.csv cannot be read, if it cannot
};

// "iteration,wall_seconds" as two numbers; nullopt for a line that is not (one being written).
std::optional<std::pair<double, double>> timing_row(const std::string& line) {
  const auto comma = line.find(',');
  if (comma == std::string::npos) return std::nullopt;
  const auto number = [](const std::string& text) -> std::optional<double> {
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v)) return std::nullopt;
    return v;
  };
  const auto i = number(line.substr(0, comma)), t = number(line.substr(comma + 1));
  if (!i || !t) return std::nullopt;
  return std::pair{*i, *t};
}

// The last evaluation, read by column name (report::read_metrics: the names come from
// metrics.csv's column table), and the speed over the last two timing rows. A metrics.csv that
// cannot be read makes the run "damaged" (its own line), not the whole status fail; a timing
// line that is not two numbers only leaves the speed unknown.
Progress progress_of(const fs::path& dir) {
  Progress p;
  if (fs::exists(dir / "metrics.csv")) {
    try {
      const report::Curve curve = report::read_metrics(dir / "metrics.csv");
      if (!curve.iteration.empty()) {
        p.iteration = curve.iteration.back();
        p.avg_reward = curve.score.back();  // read_metrics reads avg_reward by default
      }
    } catch (const Error& e) {
      p.damaged = e.what();
    }
  }
  const auto timing = nonempty_lines(dir / "timing.csv");
  if (timing.size() >= 3) {
    const auto a = timing_row(timing[timing.size() - 2]), b = timing_row(timing.back());
    if (a && b && b->second > a->second) p.rate = (b->first - a->first) / (b->second - a->second);
  }
  return p;
}

// The iteration a stopped run resumes from: its checkpoint's (progress.json, read without the
// checksums a resume verifies), which is later than the last metrics row when the run was
// stopped between evaluations. nullopt when there is none or it cannot be read.
std::optional<std::int64_t> checkpoint_iteration(const fs::path& dir) {
  for (const char* name : {"checkpoint", "checkpoint.old"}) {
    std::ifstream in(dir / name / "progress.json");
    if (!in) continue;
    const auto j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_object() && j.contains("iteration") && j["iteration"].is_number_integer())
      return j["iteration"].get<std::int64_t>();
  }
  return std::nullopt;
}

// The last error line of a run's log, unless an evaluation was logged after it (the run was
// resumed and went on: that error is history).
std::string last_error(const fs::path& log) {
  std::string found;
  std::ifstream in(log);
  for (std::string line; std::getline(in, line);)
    if (line.find("error") != std::string::npos || line.find("FAILED") != std::string::npos)
      found = line;
    else if (line.rfind("eval @ ", 0) == 0)
      found.clear();
  return found;
}

// One run as every backend sees it: running if one runs it, else queued if one holds it
// queued; `where` and `state` from the first backend (in all_backends' order) that has it.
RunActivity merged(const std::vector<RunActivity>& seen) {
  RunActivity m;
  for (const auto& a : seen) {
    if (a.kind == RunActivity::Kind::None) continue;
    if (m.where.empty()) {
      m.where = a.where;
      m.state = a.state;
    }
    if (a.kind == RunActivity::Kind::Running || m.kind == RunActivity::Kind::None) m.kind = a.kind;
  }
  return m;
}

// ", iteration I, avg reward R, N it/s, ETA S s" of a running run, as far as it is known.
std::string running_progress(const fs::path& dir, const Progress& p) {
  if (p.iteration < 0) return "";
  std::ostringstream line;
  line << ", iteration " << p.iteration << ", avg reward " << p.avg_reward;
  std::int64_t total = 0;
  try {
    total = train::load_recorded_config((dir / "config.toml").string()).run.iterations;
  } catch (const Error&) {
  }
  if (p.rate > 0) {
    line << ", " << static_cast<long>(p.rate) << " it/s";
    if (total > p.iteration)
      line << ", ETA " << static_cast<long>((total - p.iteration) / p.rate) << " s";
  }
  return line.str();
}

// The status line of one run (after its path) and its kind, for the totals.
std::pair<std::string, std::string> run_status(const std::string& dir, const RunActivity& a) {
  const fs::path d(dir);
  const Progress p = progress_of(d);
  std::ostringstream line;
  if (!p.damaged.empty() && a.kind != RunActivity::Kind::Running)
    return {"damaged", "damaged: " + p.damaged};
  if (fs::exists(d / "model.pt")) {
    line << "finished, avg reward " << p.avg_reward;
    return {"finished", line.str()};
  }
  if (a.kind == RunActivity::Kind::Running)
    return {"running",
            "running" + (a.where.empty() ? "" : " (" + a.where + ")") + running_progress(d, p)};
  if (a.kind == RunActivity::Kind::Queued)
    return {"queued", "queued (" + a.where + ", " + a.state + ")"};
  if (const std::string err = last_error(dir + ".log"); !err.empty())
    return {"failed", "failed: " + err};
  if (fs::exists(d / "config.toml")) {
    const auto resumes_at = checkpoint_iteration(d);
    line << "stopped at iteration " << resumes_at.value_or(std::max<std::int64_t>(p.iteration, 0))
         << (resumes_at ? " (its checkpoint; resumable: run the grid again)"
                        : " (resumable: run the grid again)");
    return {"stopped", line.str()};
  }
  return {"not started", "not started"};
}

}  // namespace

void record_grid_runs(const std::string& grid, const std::vector<GridRun>& runs) {
  const fs::path path = fs::path(grid) / ".grid-runs";
  std::set<std::string> all;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) all.insert(line);
  for (const auto& r : runs) all.insert(fs::path(r.dir).lexically_relative(grid).string());
  std::string text;
  for (const auto& r : all) text += r + "\n";
  write_file_atomically(path, text);
}

std::vector<std::string> recorded_runs(const std::string& grid) {
  if (!fs::is_directory(grid)) throw Error("grid directory '" + grid + "' does not exist");
  const fs::path path = fs::path(grid) / ".grid-runs";
  if (!fs::exists(path))
    throw Error("'" + grid + "' is not a grid directory (no .grid-runs: run cdacn grid first)");
  std::vector<std::string> runs;
  for (const auto& line : nonempty_lines(path)) runs.push_back((fs::path(grid) / line).string());
  return runs;
}

std::string killed_by_signal_line(int signo) {
  const char* abbrev = sigabbrev_np(signo);
  return kKilledBySignal + std::to_string(signo) + " (SIG" + (abbrev ? abbrev : "?") + ")";
}

void print_grid_status(const std::string& grid, std::ostream& out, std::ostream& log) {
  const auto runs = recorded_runs(grid);
  std::vector<std::vector<RunActivity>> seen;  // [backend][run]
  for (const auto& backend : all_backends(log)) seen.push_back(backend->status(grid, runs));
  std::map<std::string, int> totals;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    std::vector<RunActivity> of_run;
    for (const auto& by_backend : seen) of_run.push_back(by_backend[i]);
    const auto [kind, text] = run_status(runs[i], merged(of_run));
    ++totals[kind];
    out << runs[i] << "  " << text << "\n";
  }
  out << runs.size() << " runs:";
  for (const char* k :
       {"finished", "running", "queued", "stopped", "failed", "damaged", "not started"})
    if (totals[k]) out << " " << totals[k] << " " << k;
  out << "\n";
}

void cancel_grid(const std::string& grid, std::ostream& log) {
  const auto runs = recorded_runs(grid);
  int cancelled = 0;
  for (const auto& backend : all_backends(log)) cancelled += backend->cancel(grid, runs);
  if (cancelled == 0) log << "cdacn grid: nothing of " << grid << " is queued or running\n";
  log << "cdacn grid: continue with the same cdacn grid command (either backend)\n";
}

}  // namespace cdacn::grid
