#include "grid/slurm_backend.hpp"

#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_io.hpp"
#include "core/run_lock.hpp"
#include "core/subprocess.hpp"
#include "grid/status.hpp"

namespace cdacn::grid {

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
  static const std::set<std::string> kActive{
      "PENDING",     "RUNNING",  "CONFIGURING", "COMPLETING", "REQUEUED", "REQUEUE_HOLD",
      "REQUEUE_FED", "RESIZING", "SUSPENDED",   "STAGE_OUT",  "SIGNALING"};
  return kActive.count(state) > 0;
}

// The user's Slurm jobs, array tasks one by one, with their comments. Error if squeue fails.
std::vector<SlurmJob> slurm_jobs() {
  const auto r = run_program({"squeue", "-h", "-r", "-o", "%i|%T|%k"});
  if (r.timed_out || r.exit_code != 0)
    throw Error("squeue failed: " + first_line(r.err.empty() ? r.out : r.err));
  return parse_squeue_jobs(r.out);
}

std::string absolute(const std::string& dir) {
  return fs::absolute(dir).lexically_normal().string();
}

// What Slurm knows of a grid's runs: the job record, every job's state, and the active jobs
// found by their array script (comment) and index, for a task whose record line was lost.
struct SlurmView {
  std::map<std::string, std::string> record;  // dir -> job id (GRID/.slurm/jobs)
  std::map<std::string, std::string> states;  // job id -> state
  std::map<std::string, std::pair<std::string, std::string>> by_script;  // dir -> (id, state)
};

SlurmView view_of(const std::string& grid) {
  SlurmView v;
  v.record = read_job_record(jobs_file(grid).string());
  const std::string scripts = absolute(slurm_dir(grid).string()) + "/";
  std::map<std::string, std::vector<std::string>> runs;  // script -> its runs, in task order
  for (const SlurmJob& j : slurm_jobs()) {
    v.states[j.id] = j.state;
    if (!active(j.state) || j.comment.rfind(scripts, 0) != 0) continue;
    auto it = runs.find(j.comment);
    if (it == runs.end())
      it = runs.emplace(j.comment, nonempty_lines(runs_file_of(j.comment))).first;
    const auto i = array_index(j.id);
    if (i && *i < it->second.size()) v.by_script[it->second[*i]] = {j.id, j.state};
  }
  return v;
}

// The task's state under Slurm, or "" when it has no job or its job has ended: its recorded
// job's, else that of an active job of its array script at its index.
std::string job_state(const SlurmView& v, const std::string& dir, std::string* job_id = nullptr) {
  const std::string key = absolute(dir);
  if (const auto it = v.record.find(key); it != v.record.end()) {
    const auto s = v.states.find(it->second);
    if (s != v.states.end() && active(s->second)) {
      if (job_id) *job_id = it->second;
      return s->second;
    }
  }
  if (const auto it = v.by_script.find(key); it != v.by_script.end()) {
    if (job_id) *job_id = it->second.first;
    return it->second.second;
  }
  return "";
}

// Submits one job array over `members` (which share threads and memory); Error with sbatch's
// message if it refuses, leaving nothing of the submission behind. Returns the job id.
std::string submit_array(const std::vector<const GridRun*>& members, const std::string& grid,
                         int threads, std::int64_t memory_mb, const SlurmOptions& options,
                         const std::string& exe, std::vector<std::string>& dirs) {
  std::error_code ec;
  std::vector<std::string> written;  // the seed configs this submission made
  for (const auto* r : members) {
    dirs.push_back(absolute(r->dir));
    if (r->status == RunStatus::New && !fs::exists(r->dir + ".toml")) {
      fs::create_directories(fs::path(r->dir).parent_path(), ec);
      write_file_atomically(r->dir + ".toml", r->config.to_toml());
      written.push_back(r->dir + ".toml");
    }
  }
  int n = 0;
  while (fs::exists(slurm_dir(grid) / ("array-" + std::to_string(n) + ".sh"))) ++n;
  const fs::path script = slurm_dir(grid) / ("array-" + std::to_string(n) + ".sh");
  write_file_atomically(
      script, slurm_batch_script(dirs, exe, absolute(script.string()),
                                 absolute(slurm_dir(grid).string()), threads, memory_mb, options));
  std::string runs;
  for (const auto& d : dirs) runs += d + "\n";
  write_file_atomically(runs_file_of(script.string()), runs);
  const auto r = run_program({"sbatch", "--parsable", script.string()});
  if (r.timed_out || r.exit_code != 0) {
    fs::remove(script, ec);  // nothing of a refused submission stays
    fs::remove(runs_file_of(script.string()), ec);
    for (const auto& f : written) fs::remove(f, ec);
    throw Error("sbatch refused the job: " + first_line(r.err.empty() ? r.out : r.err));
  }
  return first_line(r.out).substr(0, first_line(r.out).find(';'));
}

}  // namespace

bool any_given(const SlurmOptions& o) {
  return !o.partition.empty() || !o.time.empty() || !o.account.empty() || !o.qos.empty() ||
         !o.sbatch_args.empty();
}

void require_sbatch() {
  if (!find_on_path("sbatch"))
    throw Error(
        "--backend slurm: no sbatch on PATH (install Slurm's client, Debian's "
        "slurm-client, or submit from a machine of the cluster)");
}

SlurmBackend::SlurmBackend(const SlurmOptions& options, std::ostream& log)
    : options_(options), log_(log) {
  if (!options_.time.empty())
    options_.signal_seconds = signal_lead_seconds(slurm_time_seconds(options_.time));
}

int SlurmBackend::submit(const std::vector<GridRun>& runs, const std::string& grid) {
  require_sbatch();  // before anything is written
  require_slurm_path(absolute(grid));
  const bool existed = fs::exists(grid);
  create_grid_directory(grid);
  try {
    const RunLock grid_lock(grid, "grid directory");  // no local grid beside the submission
    const int status = submit_arrays(runs, grid);
    record_grid_runs(grid, runs);
    return status;
  } catch (const Error&) {
    // A refused first submission of a new grid leaves nothing. Once an array is queued, its
    // job record, script and seed configs stay (each array is recorded, with its runs in
    // .grid-runs, as soon as sbatch takes it): its tasks need them, and status shows them.
    std::error_code ec;
    if (!existed && !fs::exists(jobs_file(grid))) fs::remove_all(grid, ec);
    throw;
  }
}

int SlurmBackend::submit_arrays(const std::vector<GridRun>& runs, const std::string& grid) {
  require_sbatch();
  const std::string grid_abs = absolute(grid);
  if (grid_abs == "/tmp" || grid_abs.rfind("/tmp/", 0) == 0)
    log_ << "cdacn grid: warning: " << grid << " is under /tmp, which the cluster's other "
         << "nodes may not see; use a shared filesystem for a real cluster\n";
  const SlurmView view = view_of(grid);
  // One array per (threads, memory): the runs of a grid usually share both.
  std::map<std::pair<int, std::int64_t>, std::vector<const GridRun*>> groups;
  int busy = 0, finished = 0;
  for (const auto& r : runs) {
    if (r.status == RunStatus::Finished) {
      ++finished;
      continue;
    }
    if (!job_state(view, r.dir).empty()) {
      ++busy;
      continue;
    }
    require_unlocked(r, "submit again");
    groups[{r.config.threads_used(), run_memory_mb(r.config)}].push_back(&r);
  }
  std::error_code ec;
  fs::create_directories(slurm_dir(grid), ec);
  if (ec) throw Error("cannot create " + slurm_dir(grid).string() + ": " + ec.message());
  const std::string exe = this_program();
  int submitted = 0;
  for (const auto& [key, members] : groups) {
    std::vector<std::string> dirs;
    const std::string id = submit_array(members, grid, key.first, key.second, options_, exe, dirs);
    AppendFile out(jobs_file(grid), false);
    for (std::size_t i = 0; i < dirs.size(); ++i)
      out.write(job_record_line(id + "_" + std::to_string(i), dirs[i]));
    out.sync();
    std::vector<GridRun> queued;  // in .grid-runs before the next array is tried
    for (const GridRun* r : members) queued.push_back(*r);
    record_grid_runs(grid, queued);
    submitted += static_cast<int>(dirs.size());
    log_ << "cdacn grid: submitted " << dirs.size() << " run(s) as Slurm job " << id << " ("
         << key.first << " CPU(s), " << key.second << " MB each)\n";
  }
  log_ << "cdacn grid: " << runs.size() << " runs in " << grid << ": " << submitted
       << " submitted, " << busy << " already queued or running, " << finished
       << " finished; follow with: cdacn grid status " << grid << "\n";
  return 0;
}

std::vector<RunActivity> SlurmBackend::status(const std::string& grid,
                                              const std::vector<std::string>& dirs) {
  std::vector<RunActivity> out(dirs.size());
  if (!fs::exists(slurm_dir(grid))) return out;  // never submitted: no squeue needed
  const SlurmView view = view_of(grid);
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    std::string job;
    const std::string state = job_state(view, dirs[i], &job);
    if (state.empty()) continue;
    out[i].kind = state == "RUNNING" ? RunActivity::Kind::Running : RunActivity::Kind::Queued;
    out[i].where = "Slurm job " + job;
    out[i].state = state;
  }
  return out;
}

int SlurmBackend::cancel(const std::string& grid, const std::vector<std::string>& dirs) {
  if (!fs::exists(slurm_dir(grid))) return 0;
  const SlurmView view = view_of(grid);
  std::vector<std::string> ids{"scancel"};
  for (const auto& dir : dirs) {
    std::string job;
    if (!job_state(view, dir, &job).empty()) ids.push_back(job);
  }
  if (ids.size() == 1) return 0;
  const auto r = run_program(ids);
  if (r.timed_out || r.exit_code != 0)
    throw Error("scancel failed: " + first_line(r.err.empty() ? r.out : r.err));
  const int cancelled = static_cast<int>(ids.size() - 1);
  log_ << "cdacn grid: cancelled " << cancelled << " Slurm job(s); running runs write "
       << "their checkpoints\n";
  return cancelled;
}

}  // namespace cdacn::grid
