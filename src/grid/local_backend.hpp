#pragma once
// The local backend of `cdacn grid`: runs are child processes of this binary (`cdacn train`),
// several at once within a CPU budget, skipping finished runs and resuming interrupted ones,
// so a grid can be stopped (Ctrl-C, SIGTERM, a reboot) and started again with the same
// command. Each run's output goes to GRID/<group>/<variant>/seed<k>.log.
#include <ostream>

#include "grid/backend.hpp"

namespace cdacn::grid {

class LocalBackend : public Backend {
 public:
  // `cpus`: the budget, the sum of the running runs' threads (a run wider than it runs alone).
  LocalBackend(int cpus, std::ostream& log) : cpus_(cpus), log_(log) {}

  // Holds the grid directory's lock while it runs; SIGINT or SIGTERM is passed on to the runs,
  // which write their checkpoints (exit status 128 + the signal).
  int submit(const std::vector<GridRun>& runs, const std::string& grid) override;
  // Running: the runs whose lock a process holds (with its pid).
  std::vector<RunActivity> status(const std::string& grid,
                                  const std::vector<std::string>& dirs) override;
  // SIGTERM to the local grid process that holds the grid directory's lock, if any.
  int cancel(const std::string& grid, const std::vector<std::string>& dirs) override;

 private:
  int cpus_;
  std::ostream& log_;
};

}  // namespace cdacn::grid
