#include "cli/grid_backends.hpp"

#include <signal.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include "cli/common.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_io.hpp"
#include "core/run_lock.hpp"
#include "core/subprocess.hpp"
#include "train/config_file.hpp"
#include "train/train_config.hpp"

namespace cdacn::cli {

namespace {

namespace fs = std::filesystem;

fs::path slurm_dir(const std::string& grid) { return fs::path(grid) / ".slurm"; }
fs::path jobs_file(const std::string& grid) { return slurm_dir(grid) / "jobs"; }

std::string first_line(const std::string& text) {
  std::string line = text.substr(0, text.find('\n'));
  return line.empty() ? "(no message)" : line;
}

// Slurm states in which a job still holds or will hold its run.
bool active(const std::string& state) {
  static const std::set<std::string> kActive{"PENDING",   "RUNNING",    "CONFIGURING",
                                             "COMPLETING", "REQUEUED",   "REQUEUE_HOLD",
                                             "REQUEUE_FED", "RESIZING",  "SUSPENDED",
                                             "STAGE_OUT",  "SIGNALING"};
  return kActive.count(state) > 0;
}

// The user's Slurm jobs, array tasks one by one: job id -> state. Error if squeue fails.
std::map<std::string, std::string> slurm_jobs() {
  const auto r = run_program({"squeue", "-h", "-r", "-o", "%i|%T"});
  if (r.timed_out || r.exit_code != 0)
    throw Error("squeue failed: " + first_line(r.err.empty() ? r.out : r.err));
  return train::parse_squeue(r.out);
}

std::string absolute(const std::string& dir) { return fs::absolute(dir).lexically_normal().string(); }

// The task's state under Slurm, or "" when it has no job or its job has ended.
std::string job_state(const std::map<std::string, std::string>& record,
                      const std::map<std::string, std::string>& jobs, const std::string& dir,
                      std::string* job_id = nullptr) {
  const auto it = record.find(absolute(dir));
  if (it == record.end()) return "";
  if (job_id) *job_id = it->second;
  const auto s = jobs.find(it->second);
  return s != jobs.end() && active(s->second) ? s->second : "";
}

}  // namespace

void record_grid_runs(const std::string& grid, const std::vector<train::GridRun>& runs) {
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

void require_sbatch() {
  if (!find_on_path("sbatch"))
    throw Error("--backend slurm: no sbatch on PATH (install Slurm's client, Debian's "
                "slurm-client, or submit from a machine of the cluster)");
}

int submit_to_slurm(const std::vector<train::GridRun>& runs, const std::string& grid,
                    const train::SlurmOptions& options, const std::string& exe) {
  require_sbatch();
  const std::string grid_abs = absolute(grid);
  if (grid_abs == "/tmp" || grid_abs.rfind("/tmp/", 0) == 0)
    std::cerr << "cdacn grid: warning: " << grid << " is under /tmp, which the cluster's other "
              << "nodes may not see; use a shared filesystem for a real cluster\n";
  const auto record = train::read_job_record(jobs_file(grid).string());
  const auto jobs = slurm_jobs();
  // One array per (threads, memory): the runs of a grid usually share both.
  std::map<std::pair<int, std::int64_t>, std::vector<const train::GridRun*>> groups;
  int busy = 0, finished = 0;
  for (const auto& r : runs) {
    if (r.status == train::RunStatus::Finished) { ++finished; continue; }
    if (!job_state(record, jobs, r.dir).empty()) { ++busy; continue; }
    if (const auto pid = RunLock::holder(r.dir))
      throw Error("grid: " + r.dir + " is in use by another cdacn process" +
                  (*pid > 0 ? " (pid " + std::to_string(*pid) + ")" : std::string()) +
                  "; stop it or wait for it, then submit again");
    groups[{r.config.threads_used(), train::run_memory_mb(r.config)}].push_back(&r);
  }
  std::error_code ec;
  fs::create_directories(slurm_dir(grid), ec);
  if (ec) throw Error("cannot create " + slurm_dir(grid).string() + ": " + ec.message());
  int submitted = 0;
  for (const auto& [key, members] : groups) {
    std::vector<std::string> dirs, written;  // written: the seed configs this submission made
    for (const auto* r : members) {
      dirs.push_back(absolute(r->dir));
      if (r->status == train::RunStatus::New && !fs::exists(r->dir + ".toml")) {
        fs::create_directories(fs::path(r->dir).parent_path(), ec);
        write_file_atomically(r->dir + ".toml", r->config.to_toml());
        written.push_back(r->dir + ".toml");
      }
    }
    int n = 0;
    while (fs::exists(slurm_dir(grid) / ("array-" + std::to_string(n) + ".sh"))) ++n;
    const fs::path script = slurm_dir(grid) / ("array-" + std::to_string(n) + ".sh");
    write_file_atomically(script, train::slurm_batch_script(dirs, exe, absolute(script.string()),
                                                            absolute(slurm_dir(grid).string()),
                                                            key.first, key.second, options));
    const auto r = run_program({"sbatch", "--parsable", script.string()});
    if (r.timed_out || r.exit_code != 0) {
      fs::remove(script, ec);  // nothing of a refused submission stays
      for (const auto& f : written) fs::remove(f, ec);
      throw Error("sbatch refused the job: " + first_line(r.err.empty() ? r.out : r.err));
    }
    const std::string id = first_line(r.out).substr(0, first_line(r.out).find(';'));
    AppendFile out(jobs_file(grid), false);
    for (std::size_t i = 0; i < dirs.size(); ++i)
      out.write(train::job_record_line(id + "_" + std::to_string(i), dirs[i]));
    out.sync();
    submitted += static_cast<int>(dirs.size());
    std::cerr << "cdacn grid: submitted " << dirs.size() << " run(s) as Slurm job " << id
              << " (" << key.first << " CPU(s), " << key.second << " MB each)\n";
  }
  std::cerr << "cdacn grid: " << runs.size() << " runs in " << grid << ": " << submitted
            << " submitted, " << busy << " already queued or running, " << finished
            << " finished; follow with: cdacn grid status " << grid << "\n";
  return kExitOk;
}

namespace {

struct Progress {
  std::int64_t iteration = -1;
  double avg_reward = 0;
  double rate = 0;  // iterations per second over the last two evaluations
};

std::vector<std::string> csv_lines(const fs::path& path) {
  std::vector<std::string> lines;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) lines.push_back(line);
  return lines;
}

Progress progress_of(const fs::path& dir) {
  Progress p;
  const auto metrics = csv_lines(dir / "metrics.csv");
  if (metrics.size() >= 2) {
    std::istringstream row(metrics.back());
    std::string cell;
    std::getline(row, cell, ',');
    p.iteration = std::stoll(cell);
    std::getline(row, cell, ',');
    p.avg_reward = std::stod(cell);
  }
  const auto timing = csv_lines(dir / "timing.csv");
  if (timing.size() >= 3) {
    auto parse = [](const std::string& l) {
      const auto c = l.find(',');
      return std::pair{std::stod(l.substr(0, c)), std::stod(l.substr(c + 1))};
    };
    const auto [i1, t1] = parse(timing[timing.size() - 2]);
    const auto [i2, t2] = parse(timing.back());
    if (t2 > t1) p.rate = (i2 - i1) / (t2 - t1);
  }
  return p;
}

// The last line of the run's log that reports an error, if any.
std::string last_error(const fs::path& log) {
  std::string found;
  std::ifstream in(log);
  for (std::string line; std::getline(in, line);)
    if (line.find("error") != std::string::npos || line.find("FAILED") != std::string::npos)
      found = line;
  return found;
}

std::vector<std::string> grid_runs(const std::string& grid) {
  if (!fs::is_directory(grid)) throw Error("grid directory '" + grid + "' does not exist");
  const fs::path path = fs::path(grid) / ".grid-runs";
  if (!fs::exists(path))
    throw Error("'" + grid + "' is not a grid directory (no .grid-runs: run cdacn grid first)");
  std::vector<std::string> runs;
  for (const auto& line : csv_lines(path)) runs.push_back((fs::path(grid) / line).string());
  return runs;
}

}  // namespace

int grid_status(const std::string& grid) {
  const auto runs = grid_runs(grid);
  const auto record = train::read_job_record(jobs_file(grid).string());
  std::map<std::string, std::string> jobs;
  if (!record.empty()) jobs = slurm_jobs();
  std::map<std::string, int> totals;
  for (const auto& dir : runs) {
    const fs::path d(dir);
    std::string job;
    const std::string slurm = job_state(record, jobs, dir, &job);
    const Progress p = progress_of(d);
    std::ostringstream line;
    line << dir << "  ";
    std::string kind;
    if (fs::exists(d / "model.pt")) {
      kind = "finished";
      line << "finished, avg reward " << p.avg_reward;
    } else if (const auto pid = RunLock::holder(d); pid || slurm == "RUNNING") {
      kind = "running";
      line << "running";
      if (!job.empty() && !slurm.empty()) line << " (Slurm job " << job << ")";
      else if (pid && *pid > 0) line << " (pid " << *pid << ")";
      if (p.iteration >= 0) {
        line << ", iteration " << p.iteration << ", avg reward " << p.avg_reward;
        std::int64_t total = 0;
        try {
          total = train::load_recorded_config((d / "config.toml").string()).run.iterations;
        } catch (const Error&) {
        }
        if (p.rate > 0) {
          line << ", " << static_cast<long>(p.rate) << " it/s";
          if (total > p.iteration)
            line << ", ETA " << static_cast<long>((total - p.iteration) / p.rate) << " s";
        }
      }
    } else if (!slurm.empty()) {
      kind = "queued";
      line << "queued (Slurm job " << job << ", " << slurm << ")";
    } else if (const std::string err = last_error(dir + ".log"); !err.empty()) {
      kind = "failed";
      line << "failed: " << err;
    } else if (fs::exists(d / "config.toml")) {
      kind = "stopped";
      line << "stopped at iteration " << std::max<std::int64_t>(p.iteration, 0)
           << " (resumable: run the grid again)";
    } else {
      kind = "not started";
      line << "not started";
    }
    ++totals[kind];
    std::cout << line.str() << "\n";
  }
  std::cout << runs.size() << " runs:";
  for (const char* k : {"finished", "running", "queued", "stopped", "failed", "not started"})
    if (totals[k]) std::cout << " " << totals[k] << " " << k;
  std::cout << "\n";
  return kExitOk;
}

int grid_cancel(const std::string& grid) {
  const auto runs = grid_runs(grid);
  const auto record = train::read_job_record(jobs_file(grid).string());
  int cancelled = 0;
  if (!record.empty()) {
    const auto jobs = slurm_jobs();
    std::vector<std::string> ids{"scancel"};
    for (const auto& dir : runs) {
      std::string job;
      if (!job_state(record, jobs, dir, &job).empty()) ids.push_back(job);
    }
    if (ids.size() > 1) {
      const auto r = run_program(ids);
      if (r.timed_out || r.exit_code != 0)
        throw Error("scancel failed: " + first_line(r.err.empty() ? r.out : r.err));
      cancelled = static_cast<int>(ids.size() - 1);
      std::cerr << "cdacn grid: cancelled " << cancelled << " Slurm job(s); running runs write "
                << "their checkpoints\n";
    }
  }
  if (const auto pid = RunLock::holder(grid); pid && *pid > 0) {
    if (kill(*pid, SIGTERM) != 0) throw Error("cannot signal the grid's process " + std::to_string(*pid));
    std::cerr << "cdacn grid: sent SIGTERM to the local grid (pid " << *pid
              << "); its runs write their checkpoints\n";
    ++cancelled;
  }
  if (cancelled == 0) std::cerr << "cdacn grid: nothing of " << grid << " is queued or running\n";
  std::cerr << "cdacn grid: continue with the same cdacn grid command (either backend)\n";
  return kExitOk;
}

}  // namespace cdacn::cli
