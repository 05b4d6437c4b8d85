// `cdacn bench`: the project's own benchmark (docs/benchmarks.md). Prints medians over
// repeated runs of learner iterations/s on synthetic data, full training iterations/s,
// acting latency, environment steps/s and replay bytes per transition, with the machine and
// thread count, and the PyTorch-Python reference's iterations/s and the ratio when Debian's
// python3-torch is installed.
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <iostream>

#include <torch/utils.h>
#include <nlohmann/json.hpp>

#include "bench/bench.hpp"
#include "bench/sections.hpp"
#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "env/registry.hpp"
#include "train/trainer.hpp"

namespace cdacn::cli {

namespace {

struct BenchOptions {
  std::string env = "acrobot";
  std::string observation = "pixels";
  std::string variant = "C-DACN-G";
  std::vector<std::string> set;
  std::int64_t threads = 0;
  std::int64_t iterations = 0;        // 0: 100 (pixels) or 2000 (state)
  std::int64_t train_iterations = 0;  // 0: 300 (pixels) or 3000 (state)
  std::int64_t env_steps = 1'000'000;
  int repeats = 5;
  std::vector<std::string> only;
  std::string python = "/usr/bin/python3";  // Debian's, where python3-torch installs
  std::string reference;
  std::string json;
};

// bench/reference.py beside the build directory of this executable (build/cdacn), else in
// the source tree this binary was built from.
std::string default_reference() {
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const auto beside = exe.parent_path().parent_path() / "bench" / "reference.py";
    if (std::filesystem::exists(beside)) return beside.string();
  }
  return std::string(CDACN_SOURCE_DIR) + "/bench/reference.py";
}

std::string utc_now() {
  const std::time_t now = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  return buf;
}

std::string section_names(const std::string& separator) {
  std::string s;
  for (const auto& section : bench::sections()) s += (s.empty() ? "" : separator) + section.name;
  return s;
}

// The sections --only names, in the order they run (all without --only).
std::vector<const bench::Section*> chosen_sections(const std::vector<std::string>& only) {
  for (const auto& name : only) {
    const auto& all = bench::sections();
    if (std::none_of(all.begin(), all.end(), [&](const auto& s) { return s.name == name; }))
      throw Error("--only: unknown section '" + name + "' (known: " + section_names(", ") + ")");
  }
  std::vector<const bench::Section*> chosen;
  for (const auto& s : bench::sections())
    if (only.empty() || std::find(only.begin(), only.end(), s.name) != only.end())
      chosen.push_back(&s);
  return chosen;
}

// --json must name a new file in an existing, writable folder: checked before the bench runs,
// not when its figures are written minutes later. Anything but a regular file at the name
// (a symbolic link, even a dangling one; a device; a named pipe) is refused as such.
void check_json_path(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw Error("--json: '" + path + "' is a directory, not a file");
  try {
    require_replaceable(path);
  } catch (const Error& e) {
    throw Error(std::string("--json: ") + e.what());
  }
  if (fs::exists(path, ec))
    throw Error("--json: '" + path + "' already exists (refusing to overwrite)");
  const fs::path parent =
      fs::path(path).parent_path().empty() ? fs::path(".") : fs::path(path).parent_path();
  if (!fs::is_directory(parent, ec))
    throw Error("--json: folder '" + parent.string() + "' of '" + path + "' does not exist");
  if (access(parent.c_str(), W_OK | X_OK) != 0)
    throw Error("--json: cannot write in '" + parent.string() + "': " + std::strerror(errno));
}

// The variant's config with --set and --threads, and the counts (defaults by observation).
bench::SectionInput section_input(const BenchOptions& o) {
  bench::SectionInput in;
  train::TrainConfig& c = in.config;
  c = bench::variant_config(o.env, o.observation, o.variant);
  for (const auto& s : o.set) {
    const auto [k, v] = parse_override(s);
    c.set(k, v);
  }
  if (o.threads > 0) c.run.threads = o.threads;
  c.validate();
  const bool pixels = c.pixels();
  in.iterations = o.iterations > 0 ? o.iterations : pixels ? 100 : 2000;
  in.train_iterations = o.train_iterations > 0 ? o.train_iterations : pixels ? 300 : 3000;
  in.train_iterations_given = o.train_iterations > 0;
  in.env_steps = o.env_steps;
  in.repeats = o.repeats;
  in.python = o.python;
  in.reference = o.reference.empty() ? default_reference() : o.reference;
  return in;
}

// The header line, and the JSON's description of the run.
nlohmann::json describe(const train::TrainConfig& c, int repeats) {
  const std::string date = utc_now(), machine = bench::machine_description();
  std::printf("cdacn bench: %s %s %s %s, %d thread(s); %s; %s\n", c.run.env.c_str(),
              train::to_string(c.run.observation).c_str(), c.variant().to_string().c_str(),
              agent::to_string(c.learner.precision).c_str(), c.threads_used(), machine.c_str(),
              date.c_str());
  return {{"machine", machine},
          {"date", date},
          {"env", c.run.env},
          {"observation", train::to_string(c.run.observation)},
          {"variant", c.variant().to_string()},
          {"precision", agent::to_string(c.learner.precision)},
          {"threads", c.threads_used()},
          {"repeats", repeats}};
}

void row(const std::string& what, const std::string& value) {
  std::printf("  %-44s %s\n", what.c_str(), value.c_str());
  std::fflush(stdout);
}

int run_bench(const BenchOptions& o) {
  const auto chosen = chosen_sections(o.only);
  if (!o.json.empty()) check_json_path(o.json);
  bench::SectionInput in = section_input(o);
  // What would otherwise fail after the header and the first sections were printed.
  for (const auto* s : chosen)
    if (s->check) s->check(in);
  const train::TrainConfig& c = in.config;
  train::configure_compute(in.config);  // allocator and threads, before any tensor work
  // At most one thread per core (run.threads = 256 on 2 cores crawls): TrainConfig::threads_used.
  torch::set_num_threads(c.threads_used());
  const env::EnvSpec spec = env::env_spec(c.run.env, c.env_settings);
  in.obs_dim = static_cast<std::int64_t>(spec.observation.size());
  in.action_dim = spec.action_dim;
  bench::SectionOutput out{row, describe(c, o.repeats), 0};
  for (const auto* s : chosen) s->run(in, out);
  if (!o.json.empty()) {
    try {
      write_file_atomically(o.json, out.json.dump(2) + "\n");
    } catch (const Error& e) {
      throw Error(std::string("--json: ") + e.what());
    }
  }
  return kExitOk;
}

}  // namespace

void add_bench_command(CLI::App& app, int& status) {
  auto o = std::make_shared<BenchOptions>();
  auto* cmd = app.add_subcommand(
      "bench", "Benchmark learner, training, acting, environments and replay (docs/benchmarks.md)");
  cmd->add_option("--env", o->env, "environment (default acrobot)");
  cmd->add_option("--observation", o->observation, "pixels (default) or state");
  cmd->add_option("--variant", o->variant,
                  "C-DACN-<rule>, DACN-<rule> (rule S, TD, G, H), DDPG, C-DDPG, TD3, C-TD3 "
                  "(default C-DACN-G)");
  cmd->add_option("--set", o->set, "override a training key, e.g. run.channels_last=false");
  cmd->add_option("--threads", o->threads, "torch intra-op threads (default: run.threads auto)")
      ->check(CLI::Range(0, 256));
  cmd->add_option("--iterations", o->iterations,
                  "learner iterations per repeat (default 100 pixels, 2000 state)")
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{100'000'000}));
  cmd->add_option("--train-iterations", o->train_iterations,
                  "training iterations per repeat (default 300 pixels, 3000 state)")
      ->check(CLI::Range(std::int64_t{1}, std::int64_t{100'000'000}));
  cmd->add_option("--env-steps", o->env_steps, "environment steps per repeat (default 1e6)")
      ->check(CLI::Range(std::int64_t{10}, std::int64_t{10'000'000'000}));
  cmd->add_option("--repeats", o->repeats, "repeats of every measurement (default 5)")
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--only", o->only, "sections to run: " + section_names(", ") + " (default all)")
      ->delimiter(',');
  cmd->add_option("--python", o->python, "interpreter with torch (default /usr/bin/python3)");
  cmd->add_option("--reference", o->reference, "reference script (default bench/reference.py)");
  cmd->add_option("--json", o->json, "also write the figures to this JSON file (must not exist)");
  cmd->callback([o, &status] { status = run_bench(*o); });
}

}  // namespace cdacn::cli
