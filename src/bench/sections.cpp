#include "bench/sections.hpp"

#include <algorithm>
#include <cstdio>

#include <torch/utils.h>

#include "bench/bench.hpp"
#include "core/error.hpp"

namespace cdacn::bench {

namespace {

std::string si(double v) {
  char buf[32];
  if (v >= 1e6)
    std::snprintf(buf, sizeof buf, "%.2f M", v / 1e6);
  else if (v >= 1e4)
    std::snprintf(buf, sizeof buf, "%.1f k", v / 1e3);
  else if (v >= 100)
    std::snprintf(buf, sizeof buf, "%.0f", v);
  else
    std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

// "<median> it/s  (median of <repeats>: <lowest> .. <highest>)"
std::string summary(const std::vector<double>& v, const std::string& unit) {
  const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
  return si(median(v)) + " " + unit + "  (median of " + std::to_string(v.size()) + ": " + si(*lo) +
         " .. " + si(*hi) + ")";
}

void check_learner(const SectionInput& in) {
  const auto& c = in.config;
  if (c.replay.batch_size > kLearnerMemory)
    throw Error("agent.batch_size = " + std::to_string(c.replay.batch_size) +
                " is more than the learner bench's synthetic replay memory holds (" +
                std::to_string(kLearnerMemory) + " transitions)");
}

void learner(const SectionInput& in, SectionOutput& out) {
  const auto& c = in.config;
  const auto rates = learner_rates(c, in.iterations, in.repeats, kLearnerMemory);
  out.learner_median = median(rates);
  const double flops = iteration_flops(c, in.obs_dim, in.action_dim);
  out.row("learner iteration (synthetic, batch " + std::to_string(c.replay.batch_size) + ")",
          summary(rates, "it/s"));
  char line[96];
  std::snprintf(line, sizeof line, "%.3f GFLOP/iteration -> %.1f GFLOP/s", flops / 1e9,
                flops * out.learner_median / 1e9);
  out.row("  arithmetic (layer shapes)", line);
  out.json["learner_iterations_per_second"] = rates;
  out.json["gflop_per_iteration"] = flops / 1e9;
}

// Each layer's passes alone, and what the iteration would take if it were only its layers,
// each as fast as alone: the gap to the learner iteration is everything else (elementwise
// ops, Adam, autograd, the threads' waiting) plus whatever the layers lose inside it.
void layers(const SectionInput& in, SectionOutput& out) {
  const auto& c = in.config;
  const auto timings =
      layer_timings(c, in.obs_dim, in.action_dim, c.pixels() ? 20 : 200, in.repeats);
  out.row("per layer, alone (batch " + std::to_string(c.replay.batch_size) + ")",
          "median per call, GFLOP/s, calls per iteration");
  double floor = 0;
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& l : timings) {
    char line[96];
    std::snprintf(line, sizeof line, "%8.3f ms %7.1f GFLOP/s  x%d", 1e3 * l.seconds,
                  l.flops / l.seconds / 1e9, l.per_iteration);
    out.row("  " + l.layer + " " + l.kind + " " + l.pass, line);
    floor += l.seconds * l.per_iteration;
    rows.push_back({{"layer", l.layer},
                    {"kind", l.kind},
                    {"pass", l.pass},
                    {"seconds", l.seconds},
                    {"flops", l.flops},
                    {"per_iteration", l.per_iteration}});
  }
  const double m = out.learner_median;
  char line[96];
  if (m > 0)
    std::snprintf(line, sizeof line, "%.2f ms = %.0f%% of the learner iteration's %.2f ms",
                  1e3 * floor, 100 * floor * m, 1e3 / m);
  else
    std::snprintf(line, sizeof line, "%.2f ms", 1e3 * floor);
  out.row("  all layers alone, as one iteration runs them", line);
  out.json["layers"] = rows;
  out.json["layers_seconds_per_iteration"] = floor;
}

void reference(const SectionInput& in, SectionOutput& out) {
  const auto ref = run_reference(in.python, in.reference, in.config, in.obs_dim, in.action_dim,
                                 in.iterations, in.repeats);
  if (!ref.available) {
    out.row("PyTorch-Python reference", "not available: " + ref.why);
    return;
  }
  out.row("PyTorch-Python reference (torch " + ref.version + ")", summary(ref.rates, "it/s"));
  out.json["reference_iterations_per_second"] = ref.rates;
  if (out.learner_median > 0) {
    char line[64];
    std::snprintf(line, sizeof line, "%.2fx", out.learner_median / median(ref.rates));
    out.row("  C++ / Python (medians)", line);
    out.json["ratio_to_reference"] = out.learner_median / median(ref.rates);
  }
}

void check_train(const SectionInput& in) {
  const auto batch = in.config.replay.batch_size;
  if (in.train_iterations_given && in.train_iterations <= batch)
    throw Error("--train-iterations " + std::to_string(in.train_iterations) +
                " must be more than agent.batch_size (" + std::to_string(batch) +
                "): training is timed over the iterations after the warm-up of one batch");
}

void train(const SectionInput& in, SectionOutput& out) {
  const auto& c = in.config;
  const auto rates = training_rates(c, in.train_iterations, in.repeats);
  torch::set_num_threads(c.threads_used());  // train() set run.threads as resolved
  out.row("training iteration (" + c.run.env + ", " + std::to_string(in.train_iterations) +
              " iterations)",
          summary(rates, "it/s"));
  out.json["training_iterations_per_second"] = rates;
}

void act(const SectionInput& in, SectionOutput& out) {
  const auto us = act_latency_us(in.config, in.config.pixels() ? 500 : 5000, in.repeats);
  out.row("acting latency (batch 1, inference mode)", summary(us, "us"));
  out.json["act_latency_us"] = us;
}

void env(const SectionInput& in, SectionOutput& out) {
  const std::string& name = in.config.run.env;
  const auto state = env_rates(name, false, in.env_steps, in.repeats);
  const auto render = env_rates(name, true, in.env_steps / 10, in.repeats);
  out.row(name + " steps/s (state, 1 thread)", summary(state, "steps/s"));
  out.row(name + " steps/s (with 84x84 render)", summary(render, "steps/s"));
  out.json["env_steps_per_second"] = state;
  out.json["env_render_steps_per_second"] = render;
}

void replay(const SectionInput& in, SectionOutput& out) {
  const auto& c = in.config;
  const double b = replay_bytes_per_transition(c, c.replay.capacity);
  char line[96];
  std::snprintf(line, sizeof line, "%.0f B (%.3f GB for %lld)", b,
                b * static_cast<double>(c.replay.capacity) / 1e9,
                static_cast<long long>(c.replay.capacity));
  out.row("replay bytes per transition (" + train::to_string(c.run.observation) + ")", line);
  out.json["replay_bytes_per_transition"] = b;
}

}  // namespace

const std::vector<Section>& sections() {
  static const std::vector<Section> all = {
      {"learner", check_learner, learner},
      {"layers", nullptr, layers},
      {"reference", nullptr, reference},
      {"train", check_train, train},
      {"act", nullptr, act},
      {"env", nullptr, env},
      {"replay", nullptr, replay},
  };
  return all;
}

}  // namespace cdacn::bench
