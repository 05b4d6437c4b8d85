// The registry (src/env/registry.hpp): env_spec(name, overrides) must be exactly the spec of
// make_env(name, overrides), for every registered environment, at its preset and with
// overrides that change the spec's sizes, bounds, time limit and config; and it must refuse
// what make_env refuses, with the same message.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "core/error.hpp"
#include "env/registry.hpp"
#include "test_util.hpp"

namespace cdacn::env {
namespace {

using cdacn::testing::error_of;

// Field by field (readable failures), then operator== (every field, including any added later).
void expect_same_spec(const EnvSpec& unbuilt, const EnvSpec& built, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(unbuilt.name, built.name);
  EXPECT_EQ(unbuilt.observation.low, built.observation.low);
  EXPECT_EQ(unbuilt.observation.high, built.observation.high);
  EXPECT_EQ(unbuilt.observation_names, built.observation_names);
  EXPECT_EQ(unbuilt.action_dim, built.action_dim);
  EXPECT_EQ(unbuilt.max_episode_steps, built.max_episode_steps);
  EXPECT_EQ(unbuilt.physical_state_names, built.physical_state_names);
  EXPECT_EQ(unbuilt.rgb_width, built.rgb_width);
  EXPECT_EQ(unbuilt.rgb_height, built.rgb_height);
  EXPECT_EQ(unbuilt.config, built.config);
  EXPECT_TRUE(unbuilt == built);
}

TEST(Registry, SpecWithoutAnInstanceEqualsTheBuiltEnvsSpecAtEveryPreset) {
  ASSERT_EQ(registered_envs().size(), 4u);
  for (const auto& info : registered_envs()) {
    const EnvSpec built = make_env(info.name)->spec();
    expect_same_spec(env_spec(info.name), built, info.name);
    expect_same_spec(info.spec({}), built, info.name + " (EnvInfo::spec)");
    EXPECT_EQ(built.name, info.name);
  }
}

TEST(Registry, SpecWithoutAnInstanceFollowsTheOverrides) {
  struct Case {
    std::string env;
    Overrides overrides;
  };
  const std::vector<Case> cases = {
      {"acrobot", {{"dt", "0.02"}, {"max_vel1", "7"}, {"max_episode_steps", "99"}}},
      {"acrobot-gymnasium", {{"reward", "thesis"}, {"max_vel2", "3.3"}}},
      {"bounce", {{"block_rows", "2"}, {"block_cols", "3"}, {"ball_radius", "1.5"}}},
      {"bounce", {{"max_episode_steps", "50"}, {"on_clear", "terminate"}}},
      {"pendulum", {{"max_speed", "4"}, {"g", "0"}, {"max_episode_steps", "7"}}},
  };
  for (const auto& c : cases) {
    const EnvSpec built = make_env(c.env, c.overrides)->spec();
    const EnvSpec unbuilt = env_spec(c.env, c.overrides);
    expect_same_spec(unbuilt, built, c.env + " with overrides");
    // The overrides reached the spec (not just both sides at the preset).
    EXPECT_FALSE(unbuilt == env_spec(c.env)) << c.env;
  }
  // Sizes that depend on the settings: bounce's block codes are one observation per block; its
  // default (state_blocks = counts) is two whatever the wall.
  EXPECT_EQ(
      env_spec("bounce", {{"block_rows", "2"}, {"block_cols", "3"}, {"state_blocks", "codes"}})
          .observation.size(),
      5u + 6u);
  EXPECT_EQ(env_spec("bounce", {{"block_rows", "2"}, {"block_cols", "3"}}).observation.size(), 7u);
  EXPECT_EQ(env_spec("pendulum", {{"max_speed", "4"}}).observation.high[2], 4.0);
  EXPECT_EQ(env_spec("acrobot", {{"max_episode_steps", "99"}}).max_episode_steps, 99);
}

TEST(Registry, SpecRefusesWhatMakeEnvRefusesWithTheSameMessage) {
  struct Case {
    std::string env;
    Overrides overrides;
  };
  const std::vector<Case> cases = {
      {"no-such-env", {}},
      {"acrobot", {{"no_such_setting", "1"}}},
      {"acrobot", {{"dt", "0"}}},
      {"acrobot-gymnasium", {{"reward", "sparse"}}},
      {"pendulum", {{"dt", "nan"}}},
      // Each setting valid alone, inconsistent together (checked by Bounce::spec_of).
      {"bounce", {{"paddle_width", "90"}}},
      {"bounce", {{"red_fraction", "1"}}},
      {"bounce", {{"serve_vx_max", "2"}}},
  };
  for (const auto& c : cases) {
    const std::string from_make = error_of([&] { make_env(c.env, c.overrides); });
    const std::string from_spec = error_of([&] { env_spec(c.env, c.overrides); });
    EXPECT_FALSE(from_spec.empty()) << c.env << ": env_spec accepted bad settings";
    EXPECT_EQ(from_spec, from_make) << c.env;
  }
  EXPECT_NE(error_of([] { env_spec("no-such-env"); }).find("unknown environment 'no-such-env'"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              env_spec("bounce", {{"red_fraction", "1"}});
            }).find("bounce: inconsistent settings"),
            std::string::npos);
}

}  // namespace
}  // namespace cdacn::env
