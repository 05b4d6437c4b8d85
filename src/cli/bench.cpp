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
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>
#include <torch/utils.h>

#include "bench/bench.hpp"
#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/error.hpp"
#include "env/registry.hpp"
#include "train/trainer.hpp"

namespace cdacn::cli {

namespace {

// Transitions in the learner section's synthetic replay memory.
constexpr std::int64_t kLearnerMemory = 5'000;

const std::vector<std::string> kSections = {"learner", "layers", "reference", "train", "act", "env",
                                            "replay"};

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

std::string si(double v) {
  char buf[32];
  if (v >= 1e6) std::snprintf(buf, sizeof buf, "%.2f M", v / 1e6);
  else if (v >= 1e4) std::snprintf(buf, sizeof buf, "%.1f k", v / 1e3);
  else if (v >= 100) std::snprintf(buf, sizeof buf, "%.0f", v);
  else std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

// "<median> it/s  (median of <repeats>: <lowest> .. <highest>)"
std::string summary(const std::vector<double>& v, const std::string& unit) {
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  return si(bench::median(v)) + " " + unit + "  (median of " + std::to_string(v.size()) +
         ": " + si(*lo) + " .. " + si(*hi) + ")";
}

void row(const std::string& what, const std::string& value) {
  std::printf("  %-44s %s\n", what.c_str(), value.c_str());
  std::fflush(stdout);
}

// --json must name a new file in an existing, writable folder: checked before the bench runs,
// not when its figures are written minutes later.
void check_json_path(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw Error("--json: '" + path + "' is a directory, not a file");
  if (fs::exists(path, ec))
    throw Error("--json: '" + path + "' already exists (refusing to overwrite)");
  const fs::path parent = fs::path(path).parent_path().empty() ? fs::path(".")
                                                               : fs::path(path).parent_path();
  if (!fs::is_directory(parent, ec))
    throw Error("--json: folder '" + parent.string() + "' of '" + path + "' does not exist");
  if (access(parent.c_str(), W_OK | X_OK) != 0)
    throw Error("--json: cannot write in '" + parent.string() + "': " + std::strerror(errno));
}

int run_bench(const BenchOptions& o) {
  for (const auto& s : o.only)
    if (std::find(kSections.begin(), kSections.end(), s) == kSections.end())
      throw Error("--only: unknown section '" + s + "' (known: learner, layers, reference, "
                  "train, act, env, replay)");
  const auto want = [&](const std::string& s) {
    return o.only.empty() || std::find(o.only.begin(), o.only.end(), s) != o.only.end();
  };
  if (!o.json.empty()) check_json_path(o.json);
  train::TrainConfig c = bench::variant_config(o.env, o.observation, o.variant);
  for (const auto& s : o.set) {
    const auto [k, v] = parse_override(s);
    c.set(k, v);
  }
  if (o.threads > 0) c.run.threads = o.threads;
  c.validate();
  // What would otherwise fail after the header and the first sections were printed.
  if (want("learner") && c.replay.batch_size > kLearnerMemory)
    throw Error("agent.batch_size = " + std::to_string(c.replay.batch_size) +
                " is more than the learner bench's synthetic replay memory holds (" +
                std::to_string(kLearnerMemory) + " transitions)");
  if (want("train") && o.train_iterations > 0 && o.train_iterations <= c.replay.batch_size)
    throw Error("--train-iterations " + std::to_string(o.train_iterations) +
                " must be more than agent.batch_size (" + std::to_string(c.replay.batch_size) +
                "): training is timed over the iterations after the warm-up of one batch");
  train::configure_compute(c);  // allocator and threads, before any tensor work
  // At most one thread per core (run.threads = 256 on 2 cores crawls): TrainConfig::threads_used.
  torch::set_num_threads(c.threads_used());
  const bool pixels = c.pixels();
  const std::int64_t iterations = o.iterations > 0 ? o.iterations : pixels ? 100 : 2000;
  const std::int64_t train_its =
      o.train_iterations > 0 ? o.train_iterations : pixels ? 300 : 3000;
  const env::EnvSpec spec = env::env_spec(c.run.env, c.env_settings);
  const std::int64_t obs_dim = static_cast<std::int64_t>(spec.observation.size());
  const std::int64_t action_dim = spec.action_dim;

  nlohmann::json out = {{"machine", bench::machine_description()},
                        {"date", utc_now()},
                        {"env", c.run.env},
                        {"observation", train::to_string(c.run.observation)},
                        {"variant", c.variant().to_string()},
                        {"precision", agent::to_string(c.learner.precision)},
                        {"threads", c.threads_used()},
                        {"repeats", o.repeats}};
  std::printf("cdacn bench: %s %s %s %s, %d thread(s); %s; %s\n", c.run.env.c_str(),
              train::to_string(c.run.observation).c_str(), c.variant().to_string().c_str(),
              agent::to_string(c.learner.precision).c_str(),
              c.threads_used(),
              bench::machine_description().c_str(), utc_now().c_str());
  double learner_median = 0;
  if (want("learner")) {
    const auto rates = bench::learner_rates(c, iterations, o.repeats, kLearnerMemory);
    learner_median = bench::median(rates);
    const double flops = bench::iteration_flops(c, obs_dim, action_dim);
    row("learner iteration (synthetic, batch " + std::to_string(c.replay.batch_size) + ")",
        summary(rates, "it/s"));
    char line[96];
    std::snprintf(line, sizeof line, "%.3f GFLOP/iteration -> %.1f GFLOP/s", flops / 1e9,
                  flops * learner_median / 1e9);
    row("  arithmetic (layer shapes)", line);
    out["learner_iterations_per_second"] = rates;
    out["gflop_per_iteration"] = flops / 1e9;
  }
  if (want("layers")) {
    // Each layer's passes alone, and what the iteration would take if it were only its layers,
    // each as fast as alone: the gap to the learner iteration is everything else (elementwise
    // ops, Adam, autograd, the threads' waiting) plus whatever the layers lose inside it.
    const auto layers = bench::layer_timings(c, obs_dim, action_dim, pixels ? 20 : 200, o.repeats);
    row("per layer, alone (batch " + std::to_string(c.replay.batch_size) + ")",
        "median per call, GFLOP/s, calls per iteration");
    double floor = 0;
    nlohmann::json rows = nlohmann::json::array();
    for (const auto& l : layers) {
      char line[96];
      std::snprintf(line, sizeof line, "%8.3f ms %7.1f GFLOP/s  x%d", 1e3 * l.seconds,
                    l.flops / l.seconds / 1e9, l.per_iteration);
      row("  " + l.layer + " " + l.kind + " " + l.pass, line);
      floor += l.seconds * l.per_iteration;
      rows.push_back({{"layer", l.layer}, {"kind", l.kind}, {"pass", l.pass},
                      {"seconds", l.seconds}, {"flops", l.flops},
                      {"per_iteration", l.per_iteration}});
    }
    char line[96];
    if (learner_median > 0)
      std::snprintf(line, sizeof line, "%.2f ms = %.0f%% of the learner iteration's %.2f ms",
                    1e3 * floor, 100 * floor * learner_median, 1e3 / learner_median);
    else
      std::snprintf(line, sizeof line, "%.2f ms", 1e3 * floor);
    row("  all layers alone, as one iteration runs them", line);
    out["layers"] = rows;
    out["layers_seconds_per_iteration"] = floor;
  }
  if (want("reference")) {
    const auto ref = bench::run_reference(o.python, o.reference.empty() ? default_reference()
                                                                        : o.reference,
                                          c, obs_dim, action_dim, iterations, o.repeats);
    if (!ref.available) {
      row("PyTorch-Python reference", "not available: " + ref.why);
    } else {
      row("PyTorch-Python reference (torch " + ref.version + ")", summary(ref.rates, "it/s"));
      out["reference_iterations_per_second"] = ref.rates;
      if (learner_median > 0) {
        char line[64];
        std::snprintf(line, sizeof line, "%.2fx", learner_median / bench::median(ref.rates));
        row("  C++ / Python (medians)", line);
        out["ratio_to_reference"] = learner_median / bench::median(ref.rates);
      }
    }
  }
  if (want("train")) {
    const auto rates = bench::training_rates(c, train_its, o.repeats);
    torch::set_num_threads(c.threads_used());  // train() set run.threads as resolved
    row("training iteration (" + c.run.env + ", " + std::to_string(train_its) + " iterations)",
        summary(rates, "it/s"));
    out["training_iterations_per_second"] = rates;
  }
  if (want("act")) {
    const auto us = bench::act_latency_us(c, pixels ? 500 : 5000, o.repeats);
    row("acting latency (batch 1, inference mode)", summary(us, "us"));
    out["act_latency_us"] = us;
  }
  if (want("env")) {
    const auto state = bench::env_rates(c.run.env, false, o.env_steps, o.repeats);
    const auto render = bench::env_rates(c.run.env, true, o.env_steps / 10, o.repeats);
    row(c.run.env + " steps/s (state, 1 thread)", summary(state, "steps/s"));
    row(c.run.env + " steps/s (with 84x84 render)", summary(render, "steps/s"));
    out["env_steps_per_second"] = state;
    out["env_render_steps_per_second"] = render;
  }
  if (want("replay")) {
    const double b = bench::replay_bytes_per_transition(c, c.replay.capacity);
    char line[96];
    std::snprintf(line, sizeof line, "%.0f B (%.3f GB for %lld)", b,
                  b * static_cast<double>(c.replay.capacity) / 1e9,
                  static_cast<long long>(c.replay.capacity));
    row("replay bytes per transition (" + train::to_string(c.run.observation) + ")", line);
    out["replay_bytes_per_transition"] = b;
  }
  if (!o.json.empty()) {
    std::ofstream f(o.json);
    f << out.dump(2) << '\n';
    if (!f) throw Error("--json: cannot write '" + o.json + "'");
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
  cmd->add_option("--only", o->only,
                  "sections to run: learner, layers, reference, train, act, env, replay (default all)")
      ->delimiter(',');
  cmd->add_option("--python", o->python, "interpreter with torch (default /usr/bin/python3)");
  cmd->add_option("--reference", o->reference, "reference script (default bench/reference.py)");
  cmd->add_option("--json", o->json, "also write the figures to this JSON file (must not exist)");
  cmd->callback([o, &status] { status = run_bench(*o); });
}

}  // namespace cdacn::cli
