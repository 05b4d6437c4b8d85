#pragma once
// The Slurm backend of `cdacn grid` (docs/cluster.md): the runs go to Slurm as job arrays
// (grid/slurm_script.hpp writes their batch scripts), their job ids to GRID/.slurm/jobs;
// sbatch, squeue and scancel run through core/subprocess.hpp.
#include <ostream>

#include "grid/backend.hpp"
#include "grid/slurm_script.hpp"

namespace cdacn::grid {

// Whether any Slurm option (--partition, --time, --account, --qos, --sbatch-arg) was given.
bool any_given(const SlurmOptions& options);

// Error unless sbatch is on PATH.
void require_sbatch();

class SlurmBackend : public Backend {
 public:
  // Error for a --time Slurm does not take; the signal before the limit follows from it.
  SlurmBackend(const SlurmOptions& options, std::ostream& log);

  // Submits the runs that are neither finished, nor queued or running under Slurm, nor held by
  // a local process, as job arrays (one per thread count and memory request), holding the grid
  // directory's lock meanwhile. A refused first submission leaves no grid directory.
  int submit(const std::vector<GridRun>& runs, const std::string& grid) override;
  // The state of each run's last job in squeue (RUNNING: running; PENDING and the other
  // active states: queued).
  std::vector<RunActivity> status(const std::string& grid,
                                  const std::vector<std::string>& dirs) override;
  // scancel of every queued or running job of the runs.
  int cancel(const std::string& grid, const std::vector<std::string>& dirs) override;

 private:
  int submit_arrays(const std::vector<GridRun>& runs, const std::string& grid);

  SlurmOptions options_;
  std::ostream& log_;
};

}  // namespace cdacn::grid
