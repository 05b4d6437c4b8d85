// The Variant-to-config mapping and its two users: `cdacn bench --variant` (bench::variant_config)
// and the grid's runs (train::plan_grid). Both mappings as they were before they shared one home
// are kept here verbatim (old_bench_config, old_grid_configs), and every variant either plans
// must still get the config (compared as config.toml text) or the error it got then.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "agent/variant.hpp"
#include "bench/bench.hpp"
#include "core/error.hpp"
#include "env/registry.hpp"
#include "grid/plan.hpp"
#include "test_util.hpp"
#include "train/presets.hpp"

namespace cdacn::train {
namespace {

using grid::base_config;
using grid::GridRun;
using grid::GridSpec;
using grid::plan_grid;

// bench::variant_config before config_for (src/bench/bench.cpp at b7ce0ad).
TrainConfig old_bench_config(const std::string& env, const std::string& observation,
                             const std::string& variant) {
  TrainConfig c;
  c.run.env = env;
  c.run.observation = observation_names().parse(observation);
  const auto v = agent::Variant::try_parse(variant);
  if (!v)
    throw Error("unknown variant '" + variant +
                "' (known: C-DACN-<rule> or DACN-<rule> with rule S, TD, G or H; DDPG, C-DDPG, "
                "TD3, C-TD3; -summed after a consolidated one)");
  if (v->algorithm != agent::Algorithm::Thesis)
    apply_baseline(c, v->algorithm == agent::Algorithm::DDPG ? "ddpg" : "td3");
  c.net.consolidated = v->consolidated;
  c.learner.rule = v->rule;
  if (v->summed) c.learner.torso_update = agent::TorsoUpdate::Summed;
  if (c.variant() != *v)  // "-summed" without a shared torso
    throw Error("variant '" + variant +
                "' has no configuration (-summed needs a consolidated network)");
  c.validate();
  return c;
}

// plan_grid's configs before config_for (src/train/grid.cpp at b7ce0ad), in its order, with
// what add_run does before the overrides (the seed, validate).
std::vector<TrainConfig> old_grid_configs(const GridSpec& spec) {
  std::vector<TrainConfig> out;
  const auto add = [&](TrainConfig c, std::int64_t seed) {
    c.run.seed = seed;
    c.validate();
    out.push_back(c);
  };
  for (std::int64_t seed : spec.seeds) {
    for (const auto& env : spec.envs) {
      const TrainConfig base = base_config(env, spec.observation);
      for (bool consolidated : spec.consolidated) {
        for (const agent::ActorRule rule : spec.rules) {
          TrainConfig c = base;
          c.net.consolidated = consolidated;
          c.learner.rule = rule;
          add(c, seed);
        }
      }
      for (const auto& name : spec.baselines) {
        TrainConfig c = base;
        if (env == "pendulum" && spec.observation == Observation::State)
          c = preset(name);
        else
          apply_baseline(c, name);
        add(c, seed);
      }
    }
  }
  return out;
}

// Every variant name: each algorithm, architecture, rule and torso update (the -summed names
// without a shared torso included: they must stay errors).
std::vector<agent::Variant> every_variant() {
  std::vector<agent::Variant> out;
  for (auto algorithm : {agent::Algorithm::Thesis, agent::Algorithm::DDPG, agent::Algorithm::TD3})
    for (bool consolidated : {true, false})
      for (auto rule : {agent::ActorRule::Sample, agent::ActorRule::TemporalDifference,
                        agent::ActorRule::Gradient, agent::ActorRule::Hybrid})
        for (bool summed : {false, true}) out.push_back({algorithm, consolidated, rule, summed});
  return out;
}

// config.toml's text of the config `make` builds, or "error: <message>".
template <class Make>
std::string toml_or_error(Make&& make) {
  try {
    return make().to_toml();
  } catch (const Error& e) {
    return std::string("error: ") + e.what();
  }
}

TEST(VariantConfig, TheBenchBuildsWhatItBuiltBefore) {
  int configs = 0;
  for (const auto& info : env::registered_envs()) {
    for (const char* observation : {"state", "pixels"}) {
      for (const auto& v : every_variant()) {
        const std::string name = v.to_string();
        const std::string old =
            toml_or_error([&] { return old_bench_config(info.name, observation, name); });
        const auto now = [&] { return bench::variant_config(info.name, observation, name); };
        EXPECT_EQ(toml_or_error(now), old) << info.name << " " << observation << " " << name;
        configs += old.rfind("error: ", 0) != 0;
      }
    }
  }
  EXPECT_EQ(configs, 4 * 2 * 36);  // every name with a configuration, on every environment
}

TEST(VariantConfig, TheGridPlansWhatItPlannedBefore) {
  cdacn::testing::TempDir dir("cdacn-presets");
  for (const char* observation : {"state", "pixels"}) {
    GridSpec spec;
    spec.envs = {"acrobot", "bounce", "pendulum"};
    spec.observation = observation_names().parse(observation);
    spec.baselines = {"ddpg", "td3"};
    spec.seeds = {0, 5};
    const std::vector<GridRun> runs = plan_grid(spec, (dir.path() / "grid").string());
    const std::vector<TrainConfig> old = old_grid_configs(spec);
    ASSERT_EQ(runs.size(), old.size());
    ASSERT_EQ(runs.size(), 2u * 3u * (8u + 2u));
    for (std::size_t i = 0; i < runs.size(); ++i)
      EXPECT_EQ(runs[i].config.to_toml(), old[i].to_toml()) << runs[i].dir;
  }
}

// The one mapping is what both users build: the bench on the defaults with its environment and
// observation, the grid on base_config (or, for a baseline on Pendulum-v1 from state, its preset).
TEST(VariantConfig, BenchAndGridBuildTheirRunsWithConfigFor) {
  for (const char* observation : {"state", "pixels"}) {
    TrainConfig base;
    base.run.env = "bounce";
    base.run.observation = observation_names().parse(observation);
    for (const auto& v : every_variant()) {
      const std::string name = v.to_string();
      EXPECT_EQ(toml_or_error([&] { return bench::variant_config("bounce", observation, name); }),
                toml_or_error([&] {
                  TrainConfig c = config_for(v, base);
                  c.validate();
                  return c;
                }))
          << name;
    }
  }
  GridSpec spec;
  spec.envs = {"pendulum"};
  spec.observation = Observation::State;
  spec.rules = {agent::ActorRule::TemporalDifference};
  spec.consolidated = {false};
  spec.baselines = {"td3"};
  const std::vector<GridRun> runs = plan_grid(spec, "/nonexistent-grid");
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].config.to_toml(),
            config_for({.consolidated = false, .rule = agent::ActorRule::TemporalDifference},
                       base_config("pendulum", "state"))
                .to_toml());
  EXPECT_EQ(runs[1].config.to_toml(), config_for(baseline_variant("td3"), preset("td3")).to_toml());
  EXPECT_EQ(baseline_variant("ddpg").to_string(), "DDPG");
  EXPECT_EQ(baseline_variant("td3").to_string(), "TD3");
  EXPECT_THROW(baseline_variant("sac"), Error);
  // A -summed name needs a shared torso.
  EXPECT_THROW(config_for({.consolidated = false, .summed = true}, TrainConfig{}), Error);
}

}  // namespace
}  // namespace cdacn::train
