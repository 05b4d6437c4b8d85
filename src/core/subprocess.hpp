#pragma once
// Runs a program (without a shell: the arguments go to it as they are) and collects what it
// prints: the cluster commands the grid calls (sbatch, squeue, scancel), gnuplot for the
// report's figures, the bench's PyTorch-Python reference. Standard input is /dev/null; a
// program still running after the time limit (reading its output and waiting for its exit
// both count) is killed with SIGKILL and reported as timed out.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace cdacn {

struct ProgramResult {
  int exit_code = -1;  // the exit status, or 128 + signal
  int signal = 0;      // the signal that ended it, 0 if it exited
  bool timed_out = false;
  std::string out, err;  // standard output and standard error
};

struct ProgramOptions {
  double timeout_seconds = 60;      // 0: no limit
  std::filesystem::path directory;  // where it runs ("": this process's working directory)
  bool capture_output = true;       // false: its standard output goes to /dev/null
  bool merge_error = false;         // its standard error goes where its output goes (2>&1)
};

// The full path of `program` on PATH, if there is an executable one.
std::optional<std::string> find_on_path(const std::string& program);

// Error when the program cannot be started (not found, not executable).
ProgramResult run_program(const std::vector<std::string>& argv, const ProgramOptions& options);
ProgramResult run_program(const std::vector<std::string>& argv, double timeout_seconds = 60);

}  // namespace cdacn
