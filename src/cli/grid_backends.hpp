#pragma once
// The parts of `cdacn grid` beyond running runs here (cli/grid.cpp): the Slurm backend
// (train/slurm.hpp), the record of a grid's runs that `grid status` reads, `grid status` and
// `grid cancel` for both backends (docs/cluster.md).
#include <string>
#include <vector>

#include "train/grid.hpp"
#include "train/slurm.hpp"

namespace cdacn::cli {

// GRID/.grid-runs: every run any `cdacn grid` of this directory planned, relative to GRID, one
// per line (the union over invocations), written atomically.
void record_grid_runs(const std::string& grid, const std::vector<train::GridRun>& runs);

// Error unless sbatch is on PATH.
void require_sbatch();

// Submits the runs that are neither finished, nor queued or running under Slurm, nor held by
// a local process, as job arrays (one per thread count and memory request). Returns the exit code.
int submit_to_slurm(const std::vector<train::GridRun>& runs, const std::string& grid,
                    const train::SlurmOptions& options, const std::string& exe);

int grid_status(const std::string& grid);
int grid_cancel(const std::string& grid);

}  // namespace cdacn::cli
