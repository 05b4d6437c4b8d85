#include "grid/backend.hpp"

#include <algorithm>
#include <filesystem>
#include <map>
#include <thread>

#include "core/error.hpp"
#include "core/run_lock.hpp"
#include "grid/local_backend.hpp"
#include "grid/slurm_backend.hpp"

namespace cdacn::grid {

namespace fs = std::filesystem;

const Names<BackendKind>& backend_names() {
  static const Names<BackendKind> names(
      "backend", {{"local", BackendKind::Local}, {"slurm", BackendKind::Slurm}});
  return names;
}

int cpu_budget(const BackendOptions& options) {
  return options.cpus > 0 ? options.cpus
                          : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

std::unique_ptr<Backend> make_backend(BackendKind kind, const BackendOptions& options,
                                      std::ostream& log) {
  switch (kind) {
    case BackendKind::Local:
      if (any_given(options.slurm))
        throw Error("--partition, --time, --account, --qos and --sbatch-arg need --backend slurm");
      return std::make_unique<LocalBackend>(cpu_budget(options), log);
    case BackendKind::Slurm:
      if (options.cpus != 0)
        throw Error(
            "--cpus is the local backend's budget; under Slurm each run asks for its threads");
      return std::make_unique<SlurmBackend>(options.slurm, log);
  }
  throw Error("a grid backend without an implementation");  // unreachable for a known kind
}

std::vector<std::unique_ptr<Backend>> all_backends(std::ostream& log) {
  std::vector<std::unique_ptr<Backend>> all;
  for (const BackendKind kind : {BackendKind::Slurm, BackendKind::Local})
    all.push_back(make_backend(kind, {}, log));
  return all;
}

std::string plan_summary(const std::vector<GridRun>& runs, const std::string& grid, int cpus) {
  std::map<RunStatus, int> count;
  for (const auto& r : runs) ++count[r.status];
  return "cdacn grid: " + std::to_string(runs.size()) + " runs in " + grid + " (" +
         std::to_string(count[RunStatus::Finished]) + " finished, " +
         std::to_string(count[RunStatus::Interrupted]) + " to resume, " +
         std::to_string(count[RunStatus::New]) + " new), up to " + std::to_string(cpus) + " CPUs\n";
}

std::string this_program() {
  std::error_code ec;
  const auto p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw Error("cannot find this program's path (/proc/self/exe)");
  return p.string();
}

void create_grid_directory(const std::string& grid) {
  std::error_code ec;
  fs::create_directories(grid, ec);
  if (ec) throw Error("cannot create grid directory '" + grid + "': " + ec.message());
}

void require_unlocked(const GridRun& run, const std::string& then) {
  if (const auto pid = RunLock::holder(run.dir))
    throw Error("grid: " + run.dir + " is in use by another cdacn process" +
                (*pid > 0 ? " (pid " + std::to_string(*pid) + ")" : std::string()) +
                "; stop it or wait for it, then " + then);
}

}  // namespace cdacn::grid
