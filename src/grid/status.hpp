#pragma once
// The record of a grid's runs and the two commands that read it whatever backend ran the grid
// (docs/cluster.md, "grid status"): `cdacn grid status GRID` and `cdacn grid cancel GRID`.
#include <ostream>
#include <string>
#include <vector>

#include "grid/plan.hpp"

namespace cdacn::grid {

// GRID/.grid-runs: every run any `cdacn grid` of this directory planned, relative to GRID, one
// per line (the union over invocations), written atomically.
void record_grid_runs(const std::string& grid, const std::vector<GridRun>& runs);
// The runs GRID/.grid-runs lists, as paths under `grid`. Error when `grid` does not exist or
// has no record (not a grid directory).
std::vector<std::string> recorded_runs(const std::string& grid);

// One line per recorded run to `out` (finished, running, queued, failed, stopped, not
// started, with what every backend knows of it: grid/backend.hpp), then the totals.
void print_grid_status(const std::string& grid, std::ostream& out, std::ostream& log);
// The line a backend appends to a run's log when its `cdacn train` was killed by signal `signo`
// (a crash: the process wrote no error of its own), so that `grid status` says the run failed
// instead of calling it stopped and resumable: kKilledBySignal, the number, " (SIGX)".
// slurm_script.cpp's job script writes the same line from the same prefix.
inline constexpr const char* kKilledBySignal =
    "cdacn grid: FAILED: cdacn train was killed by signal ";
std::string killed_by_signal_line(int signo);

// Every backend's cancel, then what to do next, on `log`.
void cancel_grid(const std::string& grid, std::ostream& log);

}  // namespace cdacn::grid
