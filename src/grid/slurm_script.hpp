#pragma once
// The Slurm backend of `cdacn grid` (docs/cluster.md), the parts that are text: the batch
// script of a job array (one task per run), the memory a run asks for, the grid's job
// record (GRID/.slurm/jobs) and squeue's answer. grid/slurm_backend.cpp runs sbatch, squeue
// and scancel with them.
//
// A task trains its run with `cdacn train` (--config/--out for a new run, --resume otherwise)
// into the run's own log, as the local backend does. Slurm is asked for SIGUSR1 some time
// before the time limit (--signal=B:USR1@N): the task passes it on as SIGTERM, the run writes
// its checkpoint, and the task submits the same script again for its own array index, so a run
// longer than the time limit goes on in a new job with the same results. A preemption or
// `scontrol requeue` (the array has --requeue) sends SIGTERM: the run checkpoints and Slurm
// starts the task again later. `grid cancel` (scancel) sends SIGTERM too, and no new job follows.
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "train/train_config.hpp"

namespace cdacn::grid {

struct SlurmOptions {
  std::string partition, time, account, qos;  // passed on when given
  std::vector<std::string> sbatch_args;       // passed on as they are
  std::int64_t signal_seconds = 120;          // SIGUSR1 this long before the time limit
};

// Seconds of a Slurm time limit: "MM", "MM:SS", "HH:MM:SS", "D-HH", "D-HH:MM", "D-HH:MM:SS";
// Error naming the text otherwise (and for "0", "infinite" or "unlimited": a grid task needs a
// limit it can see coming, or none at all).
std::int64_t slurm_time_seconds(const std::string& text);
// SIGUSR1 this long before a time limit of `limit_seconds`: 120 s (a pixel run's checkpoint
// takes a few seconds), or half the limit when it is shorter than 4 minutes.
std::int64_t signal_lead_seconds(std::int64_t limit_seconds);

// Memory to ask for, in MB: the replay memory (capacity x one stored frame, uint8 84x84 for
// pixels or D floats for state, plus the frame stack's next frames) with a quarter more, and
// 1 GB for LibTorch, the networks and Adam.
std::int64_t run_memory_mb(const train::TrainConfig& config);

// Slurm may send the time limit's signal up to a minute early (sbatch(1), --signal), before
// the run's first checkpoint: the task then writes this line (with "(restart K of N); it starts
// again in job J") in the run's log and starts the run again in a new job, at most
// kEarlySignalRestarts times; the next such signal fails the run (docs/cluster.md).
inline constexpr const char* kEarlySignal =
    "cdacn grid: the time limit's signal came before the run's first checkpoint";
inline constexpr int kEarlySignalRestarts = 2;

// The batch script of one job array over `dirs` (task i trains dirs[i]), `script` being the
// path it is written to (the task submits it again at a time limit). Error for an empty list.
std::string slurm_batch_script(const std::vector<std::string>& dirs, const std::string& exe,
                               const std::string& script, const std::string& output_dir,
                               int threads, std::int64_t memory_mb, const SlurmOptions& options);

// GRID/.slurm/jobs: one line "JOBID<TAB>RUN_DIR" per submitted task (JOBID is ARRAY_TASK, e.g.
// 17_3), appended; a run's job is its last line.
std::string job_record_line(const std::string& job_id, const std::string& dir);
std::map<std::string, std::string> read_job_record(const std::string& path);  // dir -> job id

// squeue -h -r -o '%i|%T': job id -> state (PENDING, RUNNING, ...), one array task per line.
std::map<std::string, std::string> parse_squeue(const std::string& text);

// One job of squeue -h -r -o '%i|%T|%k' (id, state, comment). Every array's jobs carry their
// batch script's path as their comment (#SBATCH --comment), a resubmitted task's too, so a
// task is found by its script and array index even when its line in GRID/.slurm/jobs was
// lost (the task's printf after its own sbatch).
struct SlurmJob {
  std::string id, state, comment;
};
std::vector<SlurmJob> parse_squeue_jobs(const std::string& text);
// The array index of a task's job id ("17_3" -> 3); nullopt for an id that is not one.
std::optional<std::size_t> array_index(const std::string& job_id);
// GRID/.slurm/array-N.sh's runs, one per line in array-N.sh.runs (written with the script).
std::string runs_file_of(const std::string& script);

// Single-quoted for bash: it'd -> 'it'\''d'.
std::string shell_quote(const std::string& s);

// A grid directory (absolute) the batch script's #SBATCH lines can carry: sbatch splits them at
// blanks and has no quoting there (a space gave "Invalid directive"), so a path with a blank,
// a quote or a control character is an Error naming it, before anything is written.
void require_slurm_path(const std::string& grid);

}  // namespace cdacn::grid
