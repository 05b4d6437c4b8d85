#pragma once
// Runs a program found on PATH and collects what it prints: for the cluster commands the grid
// calls (sbatch, squeue, scancel). Standard input is /dev/null; a program still running after
// `timeout_seconds` is killed and reported as timed out.
#include <optional>
#include <string>
#include <vector>

namespace cdacn {

struct ProgramResult {
  int exit_code = -1;      // the exit status, or 128 + signal
  bool timed_out = false;
  std::string out, err;    // standard output and standard error
};

// The full path of `program` on PATH, if there is an executable one.
std::optional<std::string> find_on_path(const std::string& program);

// Error when the program cannot be started (not found, not executable).
ProgramResult run_program(const std::vector<std::string>& argv, double timeout_seconds = 60);

}  // namespace cdacn
