// Learning from a teacher (thesis section VII; docs/teachers.md): `train --demonstrations FILE`
// prefills replay memory with the teacher's transitions and, with agent.demo_fraction, mixes them
// into every minibatch; both resume exactly, and a wrong or changed file is a clear error.
#include <gtest/gtest.h>

#include <algorithm>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.hpp"
#include "env/registry.hpp"
#include "teach/demonstrations.hpp"
#include "test_util.hpp"
#include "train/presets.hpp"
#include "train/trainer.hpp"
#include "train_util.hpp"

namespace cdacn::train {
namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& p) { return cdacn::testing::read_file(p); }

std::vector<std::string> last_row(const fs::path& csv) {
  std::istringstream in(read(csv));
  std::string line, last;
  while (std::getline(in, line)) last = line;
  std::vector<std::string> f;
  std::istringstream row(last);
  for (std::string x; std::getline(row, x, ',');) f.push_back(x);
  return f;
}

// Two pendulum episodes (400 transitions) of a constant-torque "teacher".
std::string write_demos(const std::string& dir, double torque = 0.5,
                        std::vector<std::uint64_t> seeds = {7u, 8u},
                        const std::string& name = "demos.jsonl") {
  const auto env = env::make_env("pendulum");
  teach::Demonstrations d;
  d.env = "pendulum";
  d.env_config = env->spec().config;
  d.teacher = "scripted";
  for (std::uint64_t seed : seeds) {
    teach::DemoEpisode ep;
    ep.seed = seed;
    env->reset(seed);
    for (int t = 0; t < 200; ++t) {
      ep.actions.push_back({torque});
      ep.total_reward += env->step(ep.actions.back()).reward;
    }
    d.episodes.push_back(ep);
  }
  const std::string path = dir + "/" + name;
  teach::write_demonstrations(d, path, true);
  return path;
}

TrainConfig small(const std::string& demos) {
  TrainConfig c = cdacn::testing::short_run({.iterations = 300,
                                             .eval_every = 100,
                                             .eval_steps = 50,
                                             .warmup = 400,
                                             .eps_decay = 300,
                                             .checkpoint_every = 0});
  c.set("run.demonstrations", demos);
  return c;
}

TEST(TeacherTraining, PrefilledReplayLetsLearningStartAtOnce) {
  const cdacn::testing::TempDir tmp("cdacn-teacher");
  const std::string root = tmp.path().string();
  const std::string demos = write_demos(root);
  TrainConfig with = small(demos);
  ASSERT_TRUE(train(with, root + "/with").finished);
  // 400 teacher transitions meet the warm-up of 400: every one of the 300 iterations updates.
  EXPECT_EQ(last_row(root + "/with/metrics.csv")[10], "300");
  TrainConfig without = small("");
  without.replay.warmup = 100;
  ASSERT_TRUE(train(without, root + "/without").finished);
  EXPECT_EQ(last_row(root + "/without/metrics.csv")[10], "201");  // iterations 100..300
}

// The demonstrations are replayed in an env of their own: the training env's episodes (their
// seeds and states) do not depend on which demonstrations were replayed. With every action
// epsilon-random, two runs whose demonstrations differ in seeds and actions (same size, so the
// same updates draw the same random numbers) have the same training episodes, byte for byte,
// while what they learn differs.
TEST(TeacherTraining, ReplayedDemonstrationsLeaveTheTrainingEnvUntouched) {
  const cdacn::testing::TempDir tmp("cdacn-teacher");
  const std::string root = tmp.path().string();
  TrainConfig a = small(write_demos(root, 0.5, {7u, 8u}, "a.jsonl"));
  TrainConfig b = small(write_demos(root, -0.5, {17u, 18u}, "b.jsonl"));
  for (TrainConfig* c : {&a, &b}) {
    c->run.iterations = 700;  // three training episodes
    c->exploration.eps_start = c->exploration.eps_end = 1.0;
  }
  ASSERT_TRUE(train(a, root + "/a").finished);
  ASSERT_TRUE(train(b, root + "/b").finished);
  const std::string episodes = read(root + "/a/episodes.csv");
  EXPECT_EQ(std::count(episodes.begin(), episodes.end(), '\n'), 4);  // header + 3
  EXPECT_EQ(episodes, read(root + "/b/episodes.csv"));
  EXPECT_NE(read(root + "/a/metrics.csv"), read(root + "/b/metrics.csv"));
}

TEST(TeacherTraining, MixingIsDeterministicChangesLearningAndResumesExactly) {
  const cdacn::testing::TempDir tmp("cdacn-teacher");
  const std::string root = tmp.path().string();
  const std::string demos = write_demos(root);
  TrainConfig mix = small(demos);
  mix.replay.demo_fraction = 0.25;
  ASSERT_TRUE(train(mix, root + "/a").finished);
  ASSERT_TRUE(train(mix, root + "/b").finished);
  EXPECT_EQ(read(root + "/a/metrics.csv"), read(root + "/b/metrics.csv"));
  ASSERT_TRUE(train(small(demos), root + "/prefill").finished);
  EXPECT_NE(read(root + "/a/metrics.csv"), read(root + "/prefill/metrics.csv"));

  TrainHooks stop;
  stop.stop_requested = [](std::int64_t done) { return done == 130; };
  EXPECT_FALSE(train(mix, root + "/resumed", stop).finished);
  ASSERT_TRUE(resume(root + "/resumed").finished);
  EXPECT_EQ(read(root + "/a/metrics.csv"), read(root + "/resumed/metrics.csv"));

  // A demonstrations file changed after the checkpoint: refused, nothing changed.
  EXPECT_FALSE(train(mix, root + "/changed", stop).finished);
  write_demos(root, -0.5);
  const std::string before = read(root + "/changed/metrics.csv");
  EXPECT_THROW(resume(root + "/changed"), Error);
  EXPECT_EQ(read(root + "/changed/metrics.csv"), before);
}

TEST(TeacherTraining, BadDemonstrationSettingsAreErrors) {
  const cdacn::testing::TempDir tmp("cdacn-teacher");
  const std::string root = tmp.path().string();
  const std::string demos = write_demos(root);
  TrainConfig other_env = small(demos);
  other_env.run.env = "acrobot";
  EXPECT_THROW(other_env.validate(), Error);
  TrainConfig other_settings = small(demos);
  other_settings.set("env.max_torque", "1.5");
  EXPECT_THROW(other_settings.validate(), Error);
  EXPECT_THROW(small(root + "/missing.jsonl").validate(), Error);
  TrainConfig fraction = small("");
  fraction.replay.demo_fraction = 0.5;
  EXPECT_THROW(fraction.validate(), Error);
  // The path is stored absolute in config.toml, so a resume from elsewhere finds it.
  EXPECT_TRUE(fs::path(small(demos).run.demonstrations).is_absolute());
  EXPECT_NE(small(demos).to_toml().find("demonstrations = \"" + demos + "\""), std::string::npos);
}

}  // namespace
}  // namespace cdacn::train
