// `cdacn grid`, `grid status`, `grid cancel`: the flags. Planning is grid/plan.hpp, running a
// plan is a backend's (grid/backend.hpp: local child processes or Slurm job arrays), and
// status and cancel ask every backend (grid/status.hpp).
#include <filesystem>
#include <iostream>
#include <sstream>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/error.hpp"
#include "grid/backend.hpp"
#include "grid/plan.hpp"
#include "grid/status.hpp"

namespace cdacn::cli {

namespace {

namespace fs = std::filesystem;

// The flags as given; an empty list means grid::GridSpec's default.
struct GridOptions {
  std::string out;
  std::string envs, observation, rules, arch, baselines, seeds, seed_list;
  std::vector<std::string> set;
  std::string cpus;
  bool dry_run = false;
  std::string backend = grid::backend_names().name(grid::BackendKind::Local);
  grid::SlurmOptions slurm;
  std::string status_dir, cancel_dir;  // `grid status GRID`, `grid cancel GRID`
};

std::vector<std::string> split_list(const std::string& text, const std::string& flag) {
  std::vector<std::string> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    if (item.empty()) throw Error(flag + ": empty entry in '" + text + "'");
    out.push_back(item);
  }
  if (out.empty()) throw Error(flag + ": empty list");
  return out;
}

// One name of `names`; Error "<flag>: unknown <what> 'x' (known: ...)" otherwise.
template <class E>
E parse_name(const Names<E>& names, const std::string& name, const std::string& flag) {
  try {
    return names.parse(name);
  } catch (const Error& e) {
    throw Error(flag + ": " + e.what());
  }
}

template <class E>
std::vector<E> parse_names(const Names<E>& names, const std::string& text,
                           const std::string& flag) {
  std::vector<E> out;
  for (const auto& item : split_list(text, flag)) out.push_back(parse_name(names, item, flag));
  return out;
}

std::string joined(const std::vector<std::string>& items, const std::string& separator) {
  std::string s;
  for (const auto& i : items) s += (s.empty() ? "" : separator) + i;
  return s;
}

// "pixels (default) or state": the default's name, then the others'.
template <class E>
std::string default_or_others(const Names<E>& names, E default_value) {
  std::vector<std::string> others;
  for (const E v : names.values())
    if (v != default_value) others.push_back(names.name(v));
  return names.name(default_value) + " (default) or " + joined(others, " or ");
}

grid::GridSpec make_spec(const GridOptions& o) {
  grid::GridSpec s;
  if (!o.envs.empty()) s.envs = split_list(o.envs, "--envs");
  if (!o.observation.empty())
    s.observation = parse_name(train::observation_names(), o.observation, "--observation");
  // "none": only the baselines (e.g. to add them beside an existing thesis grid).
  if (o.rules == "none")
    s.rules.clear();
  else if (!o.rules.empty())
    s.rules = parse_names(agent::actor_rule_names(), o.rules, "--rules");
  if (!o.arch.empty()) s.consolidated = parse_names(grid::architecture_names(), o.arch, "--arch");
  if (!o.baselines.empty()) s.baselines = split_list(o.baselines, "--baselines");
  if (!o.seed_list.empty()) {
    s.seeds.clear();
    for (const auto& t : split_list(o.seed_list, "--seed-list"))
      s.seeds.push_back(parse_integer(t, "--seed-list", 0, 1'000'000'000));
  } else if (!o.seeds.empty()) {
    s.seeds.clear();
    const std::int64_t k = parse_integer(o.seeds, "--seeds", 1, 1000);
    for (std::int64_t i = 0; i < k; ++i) s.seeds.push_back(i);
  }
  for (const auto& entry : o.set) s.overrides.push_back(parse_override(entry));
  return s;
}

int run_grid(const GridOptions& o) {
  if (o.out.empty()) throw Error("--out is required");
  const auto kind = parse_name(grid::backend_names(), o.backend, "--backend");
  grid::BackendOptions options;
  options.slurm = o.slurm;
  if (!o.cpus.empty()) options.cpus = static_cast<int>(parse_integer(o.cpus, "--cpus", 1, 4096));
  const auto backend = grid::make_backend(kind, options, std::cerr);
  if (fs::exists(o.out) && !fs::is_directory(o.out))
    throw Error("grid directory '" + o.out + "' exists and is not a directory");
  const auto runs = grid::plan_grid(make_spec(o), o.out);
  if (!o.dry_run) return backend->submit(runs, o.out);
  std::cerr << grid::plan_summary(runs, o.out, grid::cpu_budget(options));
  for (const auto& r : runs)
    std::cout << r.dir << '\t' << to_string(r.status) << '\t' << r.config.threads_used()
              << " thread(s)\n";
  return kExitOk;
}

void add_plan_options(CLI::App& cmd, GridOptions& o) {
  const grid::GridSpec d;  // the defaults
  const auto rules = agent::actor_rule_names().known(",");
  cmd.add_option("--out", o.out, "grid directory (runs go to OUT/<env>-<obs>/<variant>/seed<k>)");
  cmd.add_option("--envs", o.envs,
                 "comma-separated environments (default " + joined(d.envs, ",") + ")");
  cmd.add_option("--observation", o.observation,
                 default_or_others(train::observation_names(), d.observation));
  cmd.add_option("--rules", o.rules,
                 "comma-separated actor rules (default " + rules + "; none: only --baselines)");
  cmd.add_option("--arch", o.arch, grid::architecture_names().known(",") + " (default both)");
  cmd.add_option("--baselines", o.baselines, "reference algorithms to add: ddpg,td3");
  cmd.add_option("--seeds", o.seeds,
                 "number of seeds, 0..K-1 (default " + std::to_string(d.seeds.size()) + ")");
  cmd.add_option("--seed-list", o.seed_list, "explicit comma-separated seeds")->excludes("--seeds");
  cmd.add_option("--set", o.set, "override for every run: section.key=value (repeatable)")
      ->allow_extra_args(false);
  cmd.add_option("--cpus", o.cpus, "CPU budget: sum of the runs' threads (default: all cores)");
  cmd.add_flag("--dry-run", o.dry_run, "list the runs and their status, run nothing");
}

void add_backend_options(CLI::App& cmd, GridOptions& o) {
  cmd.add_option("--backend", o.backend,
                 "local (default: child processes here) or slurm (one job array, docs/cluster.md)");
  cmd.add_option("--partition", o.slurm.partition, "Slurm partition");
  cmd.add_option("--time", o.slurm.time,
                 "Slurm time limit per job (a longer run continues in the next job)");
  cmd.add_option("--account", o.slurm.account, "Slurm account");
  cmd.add_option("--qos", o.slurm.qos, "Slurm quality of service");
  cmd.add_option("--sbatch-arg", o.slurm.sbatch_args, "passed on to sbatch (repeatable)")
      ->allow_extra_args(false);
}

}  // namespace

void add_grid_command(CLI::App& app, int& status) {
  auto o = std::make_shared<GridOptions>();
  auto* cmd = app.add_subcommand(
      "grid", "run a grid of training runs (default: the thesis's 16 variants from pixels)");
  add_plan_options(*cmd, *o);
  add_backend_options(*cmd, *o);
  auto* status_cmd = cmd->add_subcommand("status", "one line per run of GRID, then totals");
  status_cmd->add_option("grid", o->status_dir, "grid directory")->required();
  auto* cancel_cmd = cmd->add_subcommand(
      "cancel", "stop GRID's jobs (Slurm) or its local grid; checkpoints stay resumable");
  cancel_cmd->add_option("grid", o->cancel_dir, "grid directory")->required();
  cmd->require_subcommand(0, 1);
  status_cmd->callback([o, &status] {
    grid::print_grid_status(o->status_dir, std::cout, std::cerr);
    status = kExitOk;
  });
  cancel_cmd->callback([o, &status] {
    grid::cancel_grid(o->cancel_dir, std::cerr);
    status = kExitOk;
  });
  cmd->callback([o, &status, cmd] {
    if (cmd->get_subcommands().empty()) status = run_grid(*o);
  });
}

}  // namespace cdacn::cli
