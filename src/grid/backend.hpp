#pragma once
// The seam between a planned grid (grid/plan.hpp) and the ways of running it (docs/cluster.md):
// `cdacn grid --backend NAME` picks one by name; `grid status` and `grid cancel` ask every
// backend, so they see a grid whichever backend ran it (a grid may be started on a cluster
// and finished here, or the other way round).
//   local: child processes of this binary within a CPU budget (grid/local_backend.hpp)
//   slurm: job arrays, one task per run (grid/slurm_backend.hpp)
// Every backend trains a run with `cdacn train` into the run's directory and log, so the
// results are the same byte for byte whichever ran them, and resumes an interrupted run
// from its checkpoint.
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "core/names.hpp"
#include "grid/plan.hpp"
#include "grid/slurm_script.hpp"

namespace cdacn::grid {

enum class BackendKind { Local, Slurm };
const Names<BackendKind>& backend_names();  // "local", "slurm"

// What one backend knows of one run.
struct RunActivity {
  enum class Kind { None, Queued, Running };
  Kind kind = Kind::None;
  std::string where;  // "Slurm job 17_3", "pid 4711"; "" when the backend cannot say
  std::string state;  // the backend's own word for it ("PENDING")
};

class Backend {
 public:
  virtual ~Backend() = default;

  // Runs or submits the runs of `grid` that are not finished (interrupted ones resume), and
  // records them in GRID/.grid-runs (grid/status.hpp). The command's exit status: 0, 1 when
  // a run failed, 128 + the signal when it was stopped by one.
  virtual int submit(const std::vector<GridRun>& runs, const std::string& grid) = 0;
  // What the backend knows of each of `dirs`, runs of `grid`, in their order.
  virtual std::vector<RunActivity> status(const std::string& grid,
                                          const std::vector<std::string>& dirs) = 0;
  // Stops whatever the backend runs or holds queued of `grid`; running runs write their
  // checkpoints. Says what it did on the log; returns how many jobs or processes it stopped.
  virtual int cancel(const std::string& grid, const std::vector<std::string>& dirs) = 0;
};

// Every backend's options as the command line gave them.
struct BackendOptions {
  int cpus = 0;        // local: the CPU budget, the sum of the runs' threads (0: all cores)
  SlurmOptions slurm;  // slurm: passed on to sbatch
};

// The local budget: `cpus`, or every core when it is 0.
int cpu_budget(const BackendOptions& options);

// The backend `kind` with `options`, writing its messages to `log`. Error (one line, before
// anything is planned or written) for another backend's options or a bad option value.
std::unique_ptr<Backend> make_backend(BackendKind kind, const BackendOptions& options,
                                      std::ostream& log);
// One of each backend, with default options, the cluster's first: `grid status` names a run's
// first backend that has it (a run under Slurm holds its run lock too, and its job says more
// than a pid), and `grid cancel` stops the cluster's jobs before a local grid.
std::vector<std::unique_ptr<Backend>> all_backends(std::ostream& log);

// "cdacn grid: N runs in GRID (F finished, I to resume, N new), up to C CPUs": what a grid
// will do, printed before it starts (and by --dry-run).
std::string plan_summary(const std::vector<GridRun>& runs, const std::string& grid, int cpus);

// The path of this executable, which every backend runs as `cdacn train`.
std::string this_program();

// Creates the grid's directory (and its parents); Error naming it.
void create_grid_directory(const std::string& grid);

// Error when another process (a grid started twice, a killed grid's last child) holds the run
// lock of `run`: no grid writes a run beside it. `then` ends the message ("then run the grid
// again").
void require_unlocked(const GridRun& run, const std::string& then);

}  // namespace cdacn::grid
