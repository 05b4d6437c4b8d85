// Algorithm 2 through the whole trainer (thesis section VII; docs/design.md): the target copy
// happens after exactly the iterations C, 2C, ...; replay stores, and the update uses, the
// executed (exploratory) action; terminated ends bootstrapping and a truncation does not;
// evaluation neither disturbs training nor skips the untrained policy.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <vector>

#include "test_util.hpp"
#include "train/presets.hpp"
#include "train/train_config.hpp"
#include "train/trainer.hpp"
#include "train_util.hpp"

namespace cdacn::train {
namespace {

namespace fs = std::filesystem;
using cdacn::testing::lines_of;
using cdacn::testing::read_file;

// A short pendulum run of the thesis's agent: updates from iteration 32 on.
TrainConfig short_run() {
  return cdacn::testing::short_run({.iterations = 300,
                                    .eval_every = 100,
                                    .eval_steps = 20,
                                    .warmup = 32,
                                    .batch_size = 16,
                                    .eps_decay = 200,
                                    .target_period = 64,
                                    .checkpoint_every = 0});
}

bool same_parameters(nn::ActorCritic& a, nn::ActorCritic& b) {
  const auto pa = a->parameters(), pb = b->parameters();
  for (std::size_t i = 0; i < pa.size(); ++i)
    if (!torch::equal(pa[i], pb[i])) return false;
  return true;
}

TEST(Algorithm2, TargetCopyHappensAfterIterationsCTwoCAndNoOthers) {
  const cdacn::testing::TempDir tmp("cdacn-alg");
  const fs::path root = tmp.path();
  const TrainConfig c = short_run();
  std::vector<std::int64_t> synced;
  TrainHooks hooks;
  hooks.on_iteration = [&](std::int64_t done, agent::Learner& learner, const agent::TrainBatch*) {
    // Online and target agree right after a copy and nowhere else once updates have begun.
    if (done > c.replay.warmup && same_parameters(learner.online(), learner.target()))
      synced.push_back(done);
  };
  ASSERT_TRUE(train(c, (root / "run").string(), hooks).finished);
  EXPECT_EQ(synced, (std::vector<std::int64_t>{64, 128, 192, 256}));
}

struct Executed {
  std::vector<double> action;
  double reward;
  bool terminated, truncated;
};

// Every minibatch row is a transition that was executed: its action is the one sent to the
// environment (epsilon-random or pi), with that step's reward and terminal flag.
TEST(Algorithm2, ReplayStoresAndTheUpdateUsesTheExecutedAction) {
  const cdacn::testing::TempDir tmp("cdacn-alg");
  const fs::path root = tmp.path();
  TrainConfig c = short_run();
  c.exploration.eps_start = 0.5;  // both exploratory and greedy actions
  c.exploration.eps_end = 0.5;
  std::map<float, Executed> by_action;  // continuous actions: no two alike
  std::int64_t rows = 0, unmatched = 0;
  TrainHooks hooks;
  hooks.on_step = [&](std::int64_t, std::span<const double> a, const env::StepResult& r) {
    by_action[static_cast<float>(a[0])] = {
        {a.begin(), a.end()}, r.reward, r.terminated, r.truncated};
  };
  hooks.on_iteration = [&](std::int64_t, agent::Learner&, const agent::TrainBatch* b) {
    if (!b) return;
    for (std::int64_t i = 0; i < b->action.size(0); ++i, ++rows) {
      const auto it = by_action.find(b->action[i][0].item<float>());
      if (it == by_action.end()) {
        ++unmatched;
        continue;
      }
      EXPECT_EQ(b->reward[i][0].item<float>(), static_cast<float>(it->second.reward));
      EXPECT_EQ(b->terminated[i][0].item<float>(), it->second.terminated ? 1.0f : 0.0f);
    }
  };
  ASSERT_TRUE(train(c, (root / "run").string(), hooks).finished);
  EXPECT_GT(rows, 4000);
  EXPECT_EQ(unmatched, 0);
}

// Bounce with one green block that ends the episode when broken, a paddle nearly as wide as the box
// (the ball is rarely lost) and a time limit of 60 steps: some episodes terminate, others are
// truncated. Replay keeps terminated = 1 only for the former, and the critic's target is the
// bare reward exactly there.
TEST(Algorithm2, TerminationEndsBootstrappingAndTruncationDoesNot) {
  const cdacn::testing::TempDir tmp("cdacn-alg");
  const fs::path root = tmp.path();
  TrainConfig c = short_run();
  c.run.env = "bounce";
  c.run.iterations = 800;
  c.learner.target_period = 100;
  c.run.eval_every = 400;
  for (const auto& [k, v] :
       std::vector<std::pair<std::string, std::string>>{{"block_rows", "1"},
                                                        {"block_cols", "1"},
                                                        {"red_fraction", "0"},
                                                        {"on_clear", "terminate"},
                                                        {"paddle_width", "70"},
                                                        {"max_episode_steps", "60"}})
    c.set("env." + k, v);
  std::map<float, Executed> by_action;
  std::int64_t terminated_steps = 0, truncated_steps = 0, terminal_rows = 0, truncated_rows = 0;
  TrainHooks hooks;
  hooks.on_step = [&](std::int64_t, std::span<const double> a, const env::StepResult& r) {
    by_action[static_cast<float>(a[0])] = {
        {a.begin(), a.end()}, r.reward, r.terminated, r.truncated};
    terminated_steps += r.terminated;
    truncated_steps += r.truncated;
  };
  hooks.on_iteration = [&](std::int64_t, agent::Learner& learner, const agent::TrainBatch* b) {
    if (!b) return;
    const auto y = learner.compute_terms(*b, false).y;
    for (std::int64_t i = 0; i < b->action.size(0); ++i) {
      const auto it = by_action.find(b->action[i][0].item<float>());
      ASSERT_NE(it, by_action.end());
      const float term = b->terminated[i][0].item<float>();
      EXPECT_EQ(term, it->second.terminated ? 1.0f : 0.0f);
      const float r = b->reward[i][0].item<float>(), yi = y[i][0].item<float>();
      if (it->second.terminated) {
        ++terminal_rows;
        EXPECT_EQ(yi, r);  // no bootstrap
      } else if (it->second.truncated) {
        ++truncated_rows;
        EXPECT_NE(yi, r);  // bootstraps through the time limit
      }
    }
  };
  ASSERT_TRUE(train(c, (root / "run").string(), hooks).finished);
  ASSERT_GT(terminated_steps, 0) << "no episode terminated: the test's setup is wrong";
  ASSERT_GT(truncated_steps, 0) << "no episode was truncated: the test's setup is wrong";
  EXPECT_GT(terminal_rows, 0);
  EXPECT_GT(truncated_rows, 0);
}

TEST(Algorithm2, EvaluationLengthDoesNotDisturbTraining) {
  const cdacn::testing::TempDir tmp("cdacn-alg");
  const fs::path root = tmp.path();
  TrainConfig a = short_run(), b = short_run();
  b.run.eval_steps = 7;
  ASSERT_TRUE(train(a, (root / "a").string()).finished);
  ASSERT_TRUE(train(b, (root / "b").string()).finished);
  EXPECT_EQ(read_file(root / "a/episodes.csv"), read_file(root / "b/episodes.csv"));
  EXPECT_GE(lines_of(read_file(root / "a/episodes.csv")).size(), 2u);
  EXPECT_NE(read_file(root / "a/metrics.csv"), read_file(root / "b/metrics.csv"));
}

std::vector<std::string> fields(const std::string& row) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= row.size(); ++i)
    if (i == row.size() || row[i] == ',') {
      out.push_back(row.substr(start, i - start));
      start = i + 1;
    }
  return out;
}

// The curve starts at iteration 0 with the untrained policy: with the warm-up never reached,
// the policy never changes, and the iteration-0 evaluation (which starts from the same state as
// the first one) gives exactly the same figures as the evaluation at iteration 100.
TEST(Algorithm2, TheFirstMetricsRowEvaluatesTheUntrainedPolicy) {
  const cdacn::testing::TempDir tmp("cdacn-alg");
  const fs::path root = tmp.path();
  TrainConfig c = short_run();
  c.replay.warmup = 1'000;  // never reached: no update
  ASSERT_TRUE(train(c, (root / "frozen").string()).finished);
  const auto rows = lines_of(read_file(root / "frozen/metrics.csv"));
  ASSERT_EQ(rows.size(), 5u);  // header, 0, 100, 200, 300
  const auto first = fields(rows[1]), second = fields(rows[2]);
  EXPECT_EQ(first[0], "0");
  EXPECT_EQ(second[0], "100");
  EXPECT_EQ(first[1], second[1]);  // avg_reward
  EXPECT_EQ(first[2], second[2]);  // avg_q
  EXPECT_EQ(first[4], "1");        // epsilon at iteration 0
  EXPECT_EQ(first[10], "0");       // no update yet
  EXPECT_EQ(first[6], "nan");      // no training episode yet
  // With learning, the rows after it move away from it.
  ASSERT_TRUE(train(short_run(), (root / "learning").string()).finished);
  const auto learned = lines_of(read_file(root / "learning/metrics.csv"));
  EXPECT_EQ(fields(learned[1])[2], first[2]);  // the same untrained network (same seed)
  EXPECT_NE(fields(learned[2])[2], first[2]);
}

}  // namespace
}  // namespace cdacn::train
