// Training configuration (presets, TOML, --set), the training loop and its outputs, the
// evaluation protocol, determinism, and refusing to clobber results.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "env/registry.hpp"
#include "test_util.hpp"
#include "train/config_file.hpp"
#include "train/loop_state.hpp"
#include "train/presets.hpp"
#include "train/run_log.hpp"
#include "train/tensorboard.hpp"
#include "train/train_config.hpp"
#include "train/trainer.hpp"
#include "train_util.hpp"

namespace cdacn::train {
namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& p) {
  std::ifstream is(p);
  std::stringstream ss;
  ss << is.rdbuf();
  return ss.str();
}

void write(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> v;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) v.push_back(l);
  return v;
}

std::vector<std::string> csv_fields(const std::string& row) {
  std::vector<std::string> fields;
  std::istringstream in(row);
  for (std::string f; std::getline(in, f, ',');) fields.push_back(f);
  return fields;
}

// A tiny pendulum run: 600 iterations, evaluations every 200.
TrainConfig tiny(const std::string& rule = "G", bool consolidated = true) {
  TrainConfig c = cdacn::testing::short_run({.iterations = 600,
                                             .eval_every = 200,
                                             .eval_steps = 50,
                                             .warmup = 64,
                                             .batch_size = 32,
                                             .eps_decay = 400,
                                             .target_period = 100});
  c.learner.rule = agent::parse_actor_rule(rule);
  c.net.consolidated = consolidated;
  return c;
}

TEST(TrainConfig, DefaultsAreTheThesisHyperParameters) {
  TrainConfig c = preset("acrobot-state");
  EXPECT_EQ(c.learner.gamma, 0.95);
  EXPECT_EQ(c.learner.actor_lr, 2.5e-5);
  EXPECT_EQ(c.learner.critic_lr, 2.5e-5);
  EXPECT_EQ(c.replay.batch_size, 32);
  EXPECT_EQ(c.learner.target_period, 512);
  EXPECT_EQ(c.run.eval_every, 2000);
  EXPECT_EQ(c.run.eval_steps, 2000);
  EXPECT_EQ(c.exploration.epsilon(0), 1.0);
  EXPECT_DOUBLE_EQ(c.exploration.epsilon(50'000), 0.5);
  EXPECT_EQ(c.exploration.epsilon(100'000), 0.0);
  EXPECT_EQ(c.exploration.epsilon(250'000), 0.0);
  EXPECT_EQ(c.exploration.eps_start, 1.0);
  EXPECT_EQ(c.exploration.eps_end, 0.0);
  EXPECT_EQ(c.exploration.eps_decay, 100'000);
  EXPECT_EQ(c.replay.capacity, 100'000);  // not in the thesis: the project's default
  EXPECT_EQ(c.replay.warmup, 32);         // updates once replay holds one batch
  EXPECT_EQ(c.run.iterations, 100'000);
  EXPECT_EQ(c.learner.rule, agent::ActorRule::Gradient);
  EXPECT_TRUE(c.net.consolidated);
  EXPECT_EQ(c.net.routing, nn::TorsoRouting::Both);
  EXPECT_EQ(c.learner.torso_update, agent::TorsoUpdate::TwoAdam);  // steps 6 and 7: two Adams
  EXPECT_EQ(c.exploration.kind, agent::Exploration::Epsilon);
  EXPECT_EQ(c.learner.tau, 0.0);  // hard copies only
  EXPECT_FALSE(c.net.twin_critics);
  EXPECT_EQ(c.net.frames, 4);
  EXPECT_EQ(c.net.features, 256);
  EXPECT_EQ(c.net.head_hidden, 128);
  // And they reach the modules unchanged, with what the run derives filled in.
  const auto lc = c.learner_config();
  EXPECT_EQ(lc.gamma, 0.95);
  EXPECT_EQ(lc.actor_lr, 2.5e-5);
  EXPECT_EQ(lc.critic_lr, 2.5e-5);
  EXPECT_EQ(lc.torso_update, agent::TorsoUpdate::TwoAdam);
  EXPECT_EQ(lc.policy_delay, 1);
  EXPECT_EQ(lc.seed, 0x5eed5eedULL);  // run.seed 0, mixed
  const auto nc = c.net_config(4, 1);
  EXPECT_EQ(nc.leaky_slope, 0.01);
  EXPECT_EQ(nc.features, 256);
  EXPECT_EQ(nc.head_hidden, 128);
  EXPECT_EQ(nc.frames, 4);
  EXPECT_TRUE(nc.consolidated);
  EXPECT_EQ(nc.routing, nn::TorsoRouting::Both);
  EXPECT_EQ(nc.obs_dim, 4);
  EXPECT_EQ(nc.action_dim, 1);
  EXPECT_FALSE(nc.pixels);
  EXPECT_TRUE(preset("acrobot-pixels").net_config(0, 1).pixels);
  EXPECT_EQ(preset("acrobot-pixels").run.observation, Observation::Pixels);
  EXPECT_EQ(c.resolved_threads(), 1);  // auto: 1 thread for a state network
  EXPECT_EQ(preset("acrobot-pixels").resolved_threads(), 2);
  c.run.threads = 3;
  EXPECT_EQ(c.resolved_threads(), 3);
  EXPECT_EQ(preset("bounce-pixels").run.env, "bounce");
  EXPECT_THROW(preset("atari"), Error);
}

TEST(TrainConfig, VariantNamesFollowTheThesis) {
  TrainConfig c;
  c.learner.rule = agent::ActorRule::TemporalDifference;
  EXPECT_EQ(c.variant().to_string(), "C-DACN-TD");
  c.net.consolidated = false;
  c.learner.rule = agent::ActorRule::Hybrid;
  EXPECT_EQ(c.variant().to_string(), "DACN-H");
  c.learner.torso_update =
      agent::TorsoUpdate::Summed;  // no shared torso: the mode changes nothing, nor the name
  EXPECT_EQ(c.variant().to_string(), "DACN-H");
  c.net.consolidated = true;
  EXPECT_EQ(c.variant().to_string(), "C-DACN-H-summed");
  c.net.routing =
      nn::TorsoRouting::CriticOnly;  // only the critic's loss trains the torso: one Adam either way
  EXPECT_EQ(c.variant().to_string(), "C-DACN-H");
}

TEST(TrainConfig, SetValidatesKeysTypesAndRanges) {
  TrainConfig c;
  c.set("agent.rule", "TD");
  c.set("run.seed", "9");
  c.set("env.dt", "0.02");
  EXPECT_EQ(c.learner.rule, agent::ActorRule::TemporalDifference);
  EXPECT_EQ(c.run.seed, 9);
  ASSERT_EQ(c.env_settings.size(), 1u);
  EXPECT_THROW(c.set("agent.rule", "X"), Error);      // unknown rule
  EXPECT_THROW(c.set("agent.actor_lr", "0"), Error);  // lr <= 0
  EXPECT_THROW(c.set("agent.critic_lr", "-1"), Error);
  EXPECT_THROW(c.set("agent.batch_size", "many"), Error);  // wrong type
  EXPECT_THROW(c.set("agent.learning_rate", "1"), Error);  // unknown key
  EXPECT_THROW(c.set("rule", "G"), Error);                 // needs its section
  EXPECT_THROW(c.set("run.env", "cartpole"), Error);
  c.set("env.no_such_setting", "1");
  EXPECT_THROW(c.validate(), Error);  // env.* keys are checked by the environment
}

TEST(TrainConfig, WarmupBelowBatchIsRejected) {
  TrainConfig c = tiny();
  c.replay.warmup = 16;
  EXPECT_THROW(c.validate(), Error);
}

TEST(TrainConfig, TomlRoundTripAndErrors) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string dir = tmp.path().string();
  TrainConfig a = tiny("S", false);
  a.env_settings = {{"max_episode_steps", "150"}};
  write(fs::path(dir) / "a.toml", a.to_toml());
  TrainConfig b;  // start from other defaults: the file must carry everything
  load_toml(b, (fs::path(dir) / "a.toml").string());
  EXPECT_EQ(b.params().to_json(), a.params().to_json());
  EXPECT_EQ(b.to_toml(), a.to_toml());

  const auto expect_error = [&](const std::string& text, const std::string& fragment) {
    write(fs::path(dir) / "bad.toml", text);
    TrainConfig c;
    try {
      load_toml(c, (fs::path(dir) / "bad.toml").string());
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_error("[agent]\nrule = \"G\"\ngamma = \n", "line 3");  // malformed
  expect_error("[agnet]\nrule = \"G\"\n", "unknown table 'agnet'");
  expect_error("[agent]\nlearning_rate = 0.1\n", "unknown training setting");
  expect_error("[agent]\nbatch_size = \"big\"\n", "not an integer");
  expect_error("[agent]\nactor_lr = 0.0\n", "outside");
  expect_error("[agent]\nrule = [1, 2]\n", "expected a number, string or boolean");
  TrainConfig c;
  EXPECT_THROW(load_toml(c, dir + "/missing.toml"), Error);
}

TEST(Train, WritesConfigMetricsEpisodesAndModel) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string dir = tmp.path().string() + "/run";
  const TrainConfig cfg = tiny();
  train(cfg, dir);
  const auto metrics = lines(read(fs::path(dir) / "metrics.csv"));
  ASSERT_EQ(metrics.size(), 5u);  // header + evaluations at 0 (untrained), 200, 400, 600
  EXPECT_EQ(metrics[0], metrics_header(MetricsLayout::Current));
  EXPECT_EQ(metrics[1].substr(0, 2), "0,");
  EXPECT_EQ(metrics[2].substr(0, 4), "200,");
  EXPECT_EQ(metrics[4].substr(0, 4), "600,");
  // Updates start once replay holds the warm-up: iterations 64..600 -> 537 updates.
  const auto cols = csv_fields(metrics[4]);
  ASSERT_EQ(cols.size(), 14u);
  EXPECT_EQ(cols[10], "537");
  const double mean_abs = std::stod(cols[11]), saturated = std::stod(cols[12]);
  EXPECT_TRUE(mean_abs > 0 && mean_abs <= 1) << cols[11];
  EXPECT_TRUE(saturated >= 0 && saturated <= 1) << cols[12];
  // G's critic rates some replayed actions above pi(s) and some below.
  const double better = std::stod(cols[13]);
  EXPECT_TRUE(better > 0 && better < 1) << cols[13];
  // Iteration 0: no update measured it.
  EXPECT_EQ(csv_fields(metrics[1])[13], "nan");
  EXPECT_EQ(cols[5], "3");    // three 200-step pendulum episodes
  EXPECT_EQ(cols[3], "nan");  // 50 evaluation steps finish no 200-step pendulum episode
  // Wall-clock time lives in timing.csv, so metrics.csv is a pure function of the config.
  const auto timing = lines(read(fs::path(dir) / "timing.csv"));
  ASSERT_EQ(timing.size(), 5u);
  EXPECT_EQ(timing[0], kTimingHeader);
  EXPECT_EQ(timing[1].substr(0, 2), "0,");
  EXPECT_EQ(timing[4].substr(0, 4), "600,");
  EXPECT_EQ(lines(read(fs::path(dir) / "episodes.csv")).size(), 4u);
  // TensorBoard's view of metrics.csv (train/tensorboard.hpp): the version event, then one event
  // per evaluation.
  const std::string events = read(fs::path(dir) / kEventFileName);
  EXPECT_EQ(tensorboard::read_tfrecords(events).data.size(), 1u + 4u);
  EXPECT_TRUE(fs::exists(fs::path(dir) / "model.pt"));
  TrainConfig back;
  load_toml(back, (fs::path(dir) / "config.toml").string());
  EXPECT_EQ(back.params().to_json(), TrainConfig(cfg).params().to_json());

  // The saved model evaluates; a corrupt one is a clear error.
  auto run = load_run(dir);
  auto env = env::make_env("pendulum");
  Observer o(*env, false, 4);
  const auto e = evaluate(*run.learner, o, 20, 0);
  EXPECT_TRUE(std::isfinite(e.avg_reward) && std::isfinite(e.avg_q));
  EXPECT_TRUE(std::isnan(e.avg_return));
  // 400 steps: two whole episodes, whose mean return is 400 * avg_reward / 2.
  const auto two = evaluate(*run.learner, o, 400, 0);
  EXPECT_EQ(two.episodes, 2);
  EXPECT_NEAR(two.avg_return, 200 * two.avg_reward, 1e-9);
  // A config.toml whose widths differ from model.pt's (LibTorch's loader would take model.pt's
  // shapes without a word): an error naming the tensor and both shapes.
  const std::string config = read(fs::path(dir) / "config.toml");
  for (const char* key : {"features", "head_hidden"}) {
    const auto at = config.find(std::string("\n") + key + " = ");
    ASSERT_NE(at, std::string::npos) << key;
    const auto end = config.find('\n', at + 1);
    write(fs::path(dir) / "config.toml",
          config.substr(0, at) + "\n" + key + " = 17" + config.substr(end));
    const std::string msg = cdacn::testing::error_of([&] { load_run(dir); });
    EXPECT_NE(msg.find("model.pt does not fit the networks its config.toml describes"),
              std::string::npos)
        << key << ": " << msg;
    EXPECT_NE(msg.find("the config's is [17x"), std::string::npos) << key << ": " << msg;
  }
  write(fs::path(dir) / "config.toml", config);
  EXPECT_NO_THROW(load_run(dir));
  write(fs::path(dir) / "model.pt", "not a model");
  EXPECT_THROW(load_run(dir), Error);
  // A FIFO as model.pt would block the checksum's reader forever: refused unread.
  fs::remove(fs::path(dir) / "model.pt");
  ASSERT_EQ(::mkfifo((fs::path(dir) / "model.pt").c_str(), 0644), 0);
  EXPECT_NE(cdacn::testing::error_of([&] {
              load_run(dir);
            }).find("model.pt' is not a regular file (a FIFO, which would block its reader)"),
            std::string::npos);
  fs::remove(fs::path(dir) / "model.pt");
  EXPECT_THROW(load_run(dir), Error);
}

TEST(Train, TrainReturnIsNanWhenNoEpisodeEndedSinceTheLastRow) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string root = tmp.path().string();
  TrainConfig c = tiny();
  c.run.iterations = 200;  // one 200-step pendulum episode
  c.run.eval_every = 100;
  c.run.eval_steps = 5;
  train(c, root + "/run");
  const auto rows = lines(read(root + "/run/metrics.csv"));
  ASSERT_EQ(rows.size(), 4u);  // header, 0, 100, 200
  EXPECT_EQ(csv_fields(rows[1])[6], "nan");
  EXPECT_EQ(csv_fields(rows[2])[6], "nan");
  EXPECT_LT(std::stod(csv_fields(rows[3])[6]), 0.0);  // the finished episode's (negative) return
}

TEST(Train, SameSeedSameMetricsDifferentSeedDifferent) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string root = tmp.path().string();
  TrainConfig cfg = tiny("H");
  train(cfg, root + "/a");
  train(cfg, root + "/b");
  cfg.run.seed = 1;
  train(cfg, root + "/c");
  const auto a = read(root + "/a/metrics.csv");
  EXPECT_EQ(a, read(root + "/b/metrics.csv"));
  EXPECT_NE(a, read(root + "/c/metrics.csv"));
  EXPECT_EQ(read(root + "/a/episodes.csv"), read(root + "/b/episodes.csv"));
}

TEST(Train, RefusesToOverwriteAndWritesNothingForABadConfig) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string root = tmp.path().string();
  write(root + "/keep.txt", "earlier result");
  EXPECT_THROW(train(tiny(), root), Error);
  EXPECT_EQ(read(root + "/keep.txt"), "earlier result");
  EXPECT_FALSE(fs::exists(root + "/metrics.csv"));
  TrainConfig bad = tiny();
  bad.replay.warmup = 1;
  EXPECT_THROW(train(bad, root + "/new"), Error);
  EXPECT_FALSE(fs::exists(root + "/new"));
}

TEST(Train, AllEightVariantsRun) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string root = tmp.path().string();
  for (const char* rule : {"S", "TD", "G", "H"})
    for (bool consolidated : {true, false}) {
      TrainConfig c = tiny(rule, consolidated);
      c.run.iterations = 200;
      c.run.eval_every = 200;
      c.run.eval_steps = 10;
      const std::string out = root + "/" + c.variant().to_string();
      ASSERT_NO_THROW(train(c, out)) << c.variant().to_string();
      const auto rows = lines(read(out + "/metrics.csv"));
      ASSERT_EQ(rows.size(), 3u) << c.variant().to_string();
      // The share of better samples: none measured for TD, a share for the others; S moves
      // only better samples, so its active share is at most that.
      const auto last = csv_fields(rows[2]);
      ASSERT_EQ(last.size(), 14u);
      if (std::string(rule) == "TD") {
        EXPECT_EQ(last[13], "nan") << c.variant().to_string();
        continue;
      }
      const double better = std::stod(last[13]), active = std::stod(last[9]);
      EXPECT_TRUE(better > 0 && better < 1) << c.variant().to_string() << ": " << last[13];
      if (std::string(rule) == "S") {
        EXPECT_LE(active, better) << c.variant().to_string();
      }
      if (std::string(rule) == "H") {
        EXPECT_EQ(active, 1.0) << c.variant().to_string();  // every sample moves, by S or G
      }
    }
}

TEST(Train, PixelObservationsRunThroughTheConvTorso) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string root = tmp.path().string();
  TrainConfig c = tiny();
  c.run.observation = Observation::Pixels;
  c.run.iterations = 40;
  c.run.eval_every = 20;
  c.run.eval_steps = 5;
  c.replay.batch_size = 4;
  c.replay.warmup = 8;
  c.replay.capacity = 100;
  train(c, root + "/px");
  const auto metrics = lines(read(root + "/px/metrics.csv"));
  EXPECT_EQ(metrics.size(), 4u);
  // learner.txt names the backend the run trained with: auto takes the fused learner for
  // pixels; asked for by name, LibTorch's path.
  EXPECT_EQ(read(root + "/px/learner.txt"), "fused\n");
  c.learner.implementation = cdacn::agent::Implementation::LibTorch;
  train(c, root + "/px-libtorch");
  EXPECT_EQ(read(root + "/px-libtorch/learner.txt"), "libtorch\n");
}

// The tiny config's learner for pendulum (3 observations, 1 action), networks from seed 0.
std::unique_ptr<agent::Learner> pendulum_learner() {
  torch::manual_seed(0);
  const TrainConfig c = tiny();
  return std::make_unique<agent::Learner>(c.net_config(3, 1), c.learner_config());
}

TEST(Evaluate, AveragesRewardAndQOfTheGreedyPolicy) {
  auto env = env::make_env("pendulum");
  Observer o(*env, false, 4);
  const auto owned = pendulum_learner();
  agent::Learner& learner = *owned;
  // By hand: one step from reset(5) with pi's action; Q(s, pi(s)) at the reset state.
  auto ref_env = env::make_env("pendulum");
  ref_env->reset(5);
  std::vector<float> s(3);
  ref_env->observe(s);
  const auto out = learner.act_and_value(torch::from_blob(s.data(), {1, 3}));
  const double a = out.action.item<double>();
  const double r = ref_env->step(std::vector<double>{a}).reward;
  const auto e = evaluate(learner, o, 1, 5);
  EXPECT_DOUBLE_EQ(e.avg_reward, r);
  EXPECT_DOUBLE_EQ(e.avg_q, out.q.item<double>());
  // 450 steps of 200-step episodes: two finished episodes.
  EXPECT_EQ(evaluate(learner, o, 450, 5).episodes, 2);
}

// Five steps over two episodes (a time limit of 3): the averages are over all five steps, and
// the second episode starts from reset() without a seed, as by hand.
TEST(Evaluate, AveragesOverEveryStepAcrossEpisodes) {
  torch::manual_seed(0);
  TrainConfig c = tiny();
  const Overrides limit{{"max_episode_steps", "3"}};
  auto env = env::make_env("pendulum", limit);
  Observer o(*env, false, 4);
  agent::Learner learner(c.net_config(3, 1), c.learner_config());
  auto ref = env::make_env("pendulum", limit);
  ref->reset(9);
  double rewards = 0, qs = 0, first_return = 0, abs_actions = 0;
  std::vector<float> s(3);
  for (int i = 0; i < 5; ++i) {
    ref->observe(s);
    const auto out = learner.act_and_value(torch::from_blob(s.data(), {1, 3}));
    qs += out.q.item<double>();
    abs_actions += std::abs(out.action.item<double>());
    const auto r = ref->step(std::vector<double>{out.action.item<double>()});
    rewards += r.reward;
    if (i < 3) first_return += r.reward;
    if (i == 2) {
      ASSERT_TRUE(r.truncated);
      ref->reset();
    }
  }
  const auto e = evaluate(learner, o, 5, 9);
  EXPECT_DOUBLE_EQ(e.avg_reward, rewards / 5);
  EXPECT_DOUBLE_EQ(e.avg_q, qs / 5);
  EXPECT_EQ(e.episodes, 1);
  EXPECT_DOUBLE_EQ(e.avg_return, first_return);
  EXPECT_DOUBLE_EQ(e.mean_abs_action, abs_actions / 5);
  EXPECT_GT(e.mean_abs_action, 0);
}

TEST(Evaluate, ActionStatisticsByHand) {
  ActionStats a;
  EXPECT_EQ(a.mean_abs(), 0);  // before any action: 0, not NaN
  EXPECT_EQ(a.saturated_fraction(), 0);
  a.add({0.5, -1.0});
  a.add({0.995, 0.0});
  a.add({-0.99, 0.9899});
  EXPECT_EQ(a.components, 6);
  EXPECT_DOUBLE_EQ(a.mean_abs(), (0.5 + 1.0 + 0.995 + 0.99 + 0.9899) / 6);
  EXPECT_DOUBLE_EQ(a.saturated_fraction(), 3.0 / 6);  // -1, 0.995 and -0.99; not 0.9899
}

TEST(Evaluate, AnActorAtItsBoundIsSaturatedAtEveryStep) {
  // The actor's last bias pushed far up: tanh gives +1 (to float precision) at every state,
  // the stuck policy these columns are there to show.
  auto env = env::make_env("pendulum");
  Observer o(*env, false, 4);
  const auto owned = pendulum_learner();
  agent::Learner& learner = *owned;
  {
    torch::NoGradGuard no_grad;
    learner.online()->named_parameters()["actor.fc2.bias"].fill_(50.0);
  }
  const auto e = evaluate(learner, o, 30, 2);
  EXPECT_DOUBLE_EQ(e.saturated_fraction, 1.0);
  EXPECT_NEAR(e.mean_abs_action, 1.0, 1e-6);
}

// The command line: `cdacn train` on bad configs and `cdacn eval` on a finished run.
struct Ran {
  int status;
  std::string out, err;
};
Ran run_cli(const std::string& args, const std::string& dir) {
  const std::string out = dir + "/stdout", err = dir + "/stderr";
  const std::string cmd = std::string(CDACN_BINARY) + " " + args + " >" + out + " 2>" + err;
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, read(out), read(err)};
}

TEST(TrainCli, BadConfigsAreOneLineErrorsAndCreateNothing) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string root = tmp.path().string();
  write(root + "/bad.toml", "[agent]\nrule = \"Q\"\n");
  for (const std::string& args : std::vector<std::string>{
           "--set agent.rule=X", "--set agent.actor_lr=0", "--set agent.batch_size=ten",
           "--set agent.no_such_key=1", "--set env.no_such_setting=1", "--preset nope",
           "--config " + root + "/bad.toml", "--config " + root + "/missing.toml"}) {
    const Ran r = run_cli("train " + args + " --out " + root + "/out", root);
    EXPECT_EQ(r.status, 2) << args;
    EXPECT_EQ(r.err.rfind("cdacn: error: ", 0), 0u) << args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << ": " << r.err;
    EXPECT_FALSE(fs::exists(root + "/out")) << args;
  }
}

// Errors that need the output directory or the demonstrations file come before the banner
// and before --out is created.
TEST(TrainCli, OutputAndDemonstrationErrorsComeBeforeAnythingIsPrintedOrMade) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string root = tmp.path().string();
  fs::create_directories(root + "/full");
  write(root + "/full/x", "earlier result");
  write(root + "/demos.jsonl", "{\"not\": \"a teacher file\"}\n");
  for (const std::string& args : std::vector<std::string>{
           "--out " + root + "/full",
           "--demonstrations " + root + "/demos.jsonl --out " + root + "/out",
           "--demonstrations " + root + "/absent.jsonl --out " + root + "/out"}) {
    const Ran r = run_cli("train --preset quick " + args, root);
    EXPECT_EQ(r.status, 2) << args;
    EXPECT_EQ(r.err.rfind("cdacn: error: ", 0), 0u) << args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << ": " << r.err;
    EXPECT_FALSE(fs::exists(root + "/out")) << args;
  }
  EXPECT_EQ(read(root + "/full/x"), "earlier result");
}

TEST(TrainCli, TrainThenEvalPrintsBothFigures) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string root = tmp.path().string();
  const std::string quick_args =
      "--set run.iterations=300 --set run.eval_every=150 --set run.eval_steps=20 "
      "--set agent.warmup=64 --out " +
      root + "/run";
  Ran r = run_cli("train " + quick_args, root);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(lines(read(root + "/run/metrics.csv")).size(), 4u);
  r = run_cli("train " + quick_args, root);  // the same --out again: refused, kept
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("not empty"), std::string::npos) << r.err;
  EXPECT_EQ(lines(read(root + "/run/metrics.csv")).size(), 4u);
  r = run_cli("eval --run " + root + "/run --steps 50", root);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["steps"], 50);
  EXPECT_EQ(j["variant"], "C-DACN-G");
  EXPECT_TRUE(j["avg_reward"].is_number() && j["avg_q"].is_number());
  EXPECT_LE(j["avg_reward"].get<double>(), 0.0);  // pendulum rewards are never positive
  r = run_cli("eval --run " + root + "/nowhere", root);
  EXPECT_EQ(r.status, 2);

  // --trace: every greedy step as a row, and the figures are the rows' means. Pendulum's
  // episodes are 200 steps: 250 steps end one, whose return is eval_return.
  const std::string trace = root + "/trace/steps.csv";  // its folder is made
  r = run_cli("eval --run " + root + "/run --steps 250 --seed 4 --trace " + trace, root);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto e = nlohmann::json::parse(r.out);
  const std::vector<std::string> rows = lines(read(trace));
  ASSERT_EQ(rows.size(), 251u);
  EXPECT_EQ(rows[0], "step,episode,q,reward,done,a0");
  double reward = 0, q = 0, first_episode = 0;
  int ends = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    std::stringstream in(rows[i]);
    std::string f[6];
    for (auto& field : f) std::getline(in, field, ',');
    EXPECT_EQ(std::stoll(f[0]), static_cast<long long>(i - 1));
    EXPECT_EQ(std::stoi(f[1]), i <= 200 ? 0 : 1) << rows[i];
    q += std::stod(f[2]);
    reward += std::stod(f[3]);
    if (i <= 200) first_episode += std::stod(f[3]);
    ends += f[4] == "1" ? 1 : 0;
    EXPECT_LE(std::abs(std::stod(f[5])), 1.0);
  }
  EXPECT_EQ(ends, 1);
  EXPECT_EQ(e["episodes"], 1);
  EXPECT_NEAR(reward / 250, e["avg_reward"].get<double>(), 1e-12 * std::abs(reward / 250));
  EXPECT_NEAR(q / 250, e["avg_q"].get<double>(), 1e-9 * std::abs(q / 250) + 1e-12);
  EXPECT_NEAR(first_episode, e["eval_return"].get<double>(), 1e-9 * std::abs(first_episode));
  // The same evaluation without a trace prints the same figures; with no episode ended,
  // eval_return is null.
  r = run_cli("eval --run " + root + "/run --steps 250 --seed 4", root);
  EXPECT_EQ(nlohmann::json::parse(r.out), e);
  r = run_cli("eval --run " + root + "/run --steps 20", root);
  EXPECT_TRUE(nlohmann::json::parse(r.out)["eval_return"].is_null()) << r.out;
  // An existing trace is kept without --force, replaced with it; a folder is not a trace file.
  r = run_cli("eval --run " + root + "/run --steps 5 --trace " + trace, root);
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("already exists (use --force to overwrite it)"), std::string::npos) << r.err;
  EXPECT_EQ(lines(read(trace)).size(), 251u);
  r = run_cli("eval --run " + root + "/run --steps 5 --trace " + trace + " --force", root);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(lines(read(trace)).size(), 6u);
  r = run_cli("eval --run " + root + "/run --steps 5 --trace " + root + "/trace", root);
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(r.out, "");
}

}  // namespace
}  // namespace cdacn::train

namespace cdacn::train {
namespace {

TEST(TrainConfig, TheKeyTableInTheDocsIsTheDeclarations) {
  const std::string doc = read(fs::path(CDACN_SOURCE_DIR) / "docs" / "training.md");
  const std::string begin = "<!-- keys:begin (cdacn train --print-keys) -->\n";
  const std::string end = "<!-- keys:end -->";
  const auto b = doc.find(begin), e = doc.find(end);
  ASSERT_NE(b, std::string::npos) << "docs/training.md has no key table marker";
  ASSERT_NE(e, std::string::npos);
  EXPECT_EQ(doc.substr(b + begin.size(), e - b - begin.size()), key_table_markdown())
      << "docs/training.md's key table differs from the declarations: replace it with the "
         "output of `build/cdacn train --print-keys`";
  // Every declared key is a row, with its default.
  TrainConfig defaults;
  const ParamSet ps = defaults.params();
  for (const auto& p : ps.params())
    EXPECT_NE(key_table_markdown().find("| `" + p.name + "` | `" + ps.get(p.name) + "` |"),
              std::string::npos)
        << p.name;
}

TEST(TrainConfig, EachKeySetsTheFieldItsModuleReads) {
  TrainConfig c;
  c.set("agent.rule", "S");
  c.set("agent.routing", "actor");
  c.set("agent.torso_update", "summed");
  c.set("agent.exploration", "ou");
  c.set("run.precision", "bf16");
  c.set("run.observation", "pixels");
  c.set("agent.batch_size", "7");
  c.set("agent.replay_capacity", "99");
  c.set("agent.eps_decay", "10");
  c.set("agent.secant_min_step", "0.5");
  c.set("agent.twin_critics", "true");
  c.set("run.channels_last", "false");
  EXPECT_EQ(c.learner.rule, agent::ActorRule::Sample);
  EXPECT_EQ(c.net.routing, nn::TorsoRouting::ActorOnly);
  EXPECT_EQ(c.learner.torso_update, agent::TorsoUpdate::Summed);
  EXPECT_EQ(c.exploration.kind, agent::Exploration::OrnsteinUhlenbeck);
  EXPECT_EQ(c.learner.precision, agent::Precision::BF16);
  EXPECT_TRUE(c.pixels());
  EXPECT_EQ(c.replay.batch_size, 7);
  EXPECT_EQ(c.replay.capacity, 99);
  EXPECT_EQ(c.exploration.eps_decay, 10);
  EXPECT_EQ(c.learner.guards.secant_min_step, 0.5);
  EXPECT_EQ(c.net_config(3, 1).critics(), 2);
  EXPECT_FALSE(c.net_config(3, 1).channels_last);
  // The recorded config names them by the same words.
  const std::string toml = c.to_toml();
  for (const char* line :
       {"rule = \"S\"", "routing = \"actor\"", "torso_update = \"summed\"", "exploration = \"ou\"",
        "precision = \"bf16\"", "observation = \"pixels\""})
    EXPECT_NE(toml.find(line), std::string::npos) << line;
}

TEST(RunLog, ARunFromBeforeTheActionColumnsGoesOnInItsOwnLayout) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string dir = tmp.path().string();
  MetricsRow row;
  row.iteration = 4;
  row.eval.mean_abs_action = 0.25;
  row.eval.saturated_fraction = 0.5;
  row.better_sample_fraction = 0.75;
  {
    RunLog log(dir, false);
    log.evaluation(row);
  }
  auto rows = lines(read(fs::path(dir) / "metrics.csv"));
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0], metrics_header(MetricsLayout::Current));
  EXPECT_EQ(rows[1], "4,0,0,0,0,0,0,0,0,0,0,0.25,0.5,0.75");
  // An older run's file: resumed, its new rows have the old columns only, and check_rows
  // accepts its header.
  for (const auto& [layout, text] :
       {std::pair{MetricsLayout::WithoutActions, "4,0,0,0,0,0,0,0,0,0,0"},
        std::pair{MetricsLayout::WithActions, "4,0,0,0,0,0,0,0,0,0,0,0.25,0.5"}}) {
    write(fs::path(dir) / "metrics.csv", metrics_header(layout) + "\n");
    {
      RunLog log(dir, true);
      log.evaluation(row);
    }
    rows = lines(read(fs::path(dir) / "metrics.csv"));
    ASSERT_EQ(rows.size(), 2u);
    EXPECT_EQ(rows[1], text);
    const auto size = fs::file_size(fs::path(dir) / "metrics.csv");
    EXPECT_NO_THROW(RunLog::check_rows(dir, {{"metrics.csv", size}}, 0, 0));
  }
  // Any other first line is not a metrics file to append to.
  write(fs::path(dir) / "metrics.csv", "iteration,reward\n");
  EXPECT_THROW(RunLog(dir, true), Error);
  EXPECT_THROW(RunLog::check_rows(dir, {{"metrics.csv", 17}}, -1, 0), Error);
}

TEST(RunLog, CutBackTouchesOnlyTheRunsLogs) {
  const cdacn::testing::TempDir tmp("cdacn-train");
  const std::string dir = tmp.path().string();
  { RunLog log(dir, false); }
  const auto header = fs::file_size(fs::path(dir) / "metrics.csv");
  {
    RunLog log(dir, true);
    MetricsRow row;
    row.iteration = 5;
    log.evaluation(row);
  }
  EXPECT_GT(fs::file_size(fs::path(dir) / "metrics.csv"), header);
  RunLog::cut_back(dir, {{"metrics.csv", header}});
  EXPECT_EQ(fs::file_size(fs::path(dir) / "metrics.csv"), header);
  // A name that is not a log (a checkpoint edited to point elsewhere) is refused, and the file
  // is left alone.
  write(fs::path(dir) / "other.txt", "keep me");
  EXPECT_THROW(RunLog::cut_back(dir, {{"other.txt", 0}}), Error);
  EXPECT_THROW(RunLog::cut_back(dir, {{"../metrics.csv", 0}}), Error);
  EXPECT_EQ(read(fs::path(dir) / "other.txt"), "keep me");
  EXPECT_THROW(RunLog::cut_back(dir, {{"episodes.csv", 1'000'000}}), Error);  // longer than it is
}

TEST(LoopState, ProgressJsonRoundTripsEveryField) {
  Progress p;
  p.config = "[run]\nseed = 3\n";
  p.loop.iteration = 1234;
  p.loop.episodes = 5;
  p.loop.evaluations = 6;
  p.loop.episode_return = -12.5;
  p.loop.episode_length = 77;
  p.loop.since_last_row = RowAccumulator{1.5, 2.5, 0.25, -3.0, 10, 5, 2, 1.75, 4};
  p.loop.episode_rng = {1, 2, 3, 4};
  p.loop.episode_actions = {{0.5}, {-1.0}};
  p.agent_rng = {5, 6, 7, 8};
  p.noise_rng = {9, 10, 11, 12};
  p.ou_state = {0.125};
  p.learner_updates = 1200;
  p.wall_seconds = 3.75;
  p.demonstrations_fingerprint = 0xcbf29ce484222325ULL;
  p.log_sizes = {{"episodes.csv", 40}, {"metrics.csv", 300}, {"timing.csv", 50}};
  const Progress q = progress_from_json(progress_to_json(p), "x");
  EXPECT_EQ(progress_to_json(q), progress_to_json(p));
  EXPECT_EQ(q.loop.since_last_row.actor_updates, 5);
  EXPECT_EQ(q.loop.since_last_row.better, 1.75);
  EXPECT_EQ(q.loop.since_last_row.better_updates, 4);
  EXPECT_EQ(q.loop.episode_actions.at(1).at(0), -1.0);
  EXPECT_EQ(q.demonstrations_fingerprint, 0xcbf29ce484222325ULL);
  EXPECT_EQ(q.log_sizes.at(1).second, 300u);
  // Not JSON, and JSON without a key or with a key of the wrong type: one-line errors.
  EXPECT_THROW(progress_from_json("{", "x"), Error);
  nlohmann::json j = nlohmann::json::parse(progress_to_json(p));
  j.erase("eval_index");
  EXPECT_THROW(progress_from_json(j.dump(), "x"), Error);
  j = nlohmann::json::parse(progress_to_json(p));
  j["iteration"] = "many";
  EXPECT_THROW(progress_from_json(j.dump(), "x"), Error);
  j = nlohmann::json::parse(progress_to_json(p));
  j["accumulator_better"] = {1.75};
  EXPECT_THROW(progress_from_json(j.dump(), "x"), Error);
  // A checkpoint from before better_sample_fraction: its sums start at zero.
  j = nlohmann::json::parse(progress_to_json(p));
  j.erase("accumulator_better");
  const Progress old = progress_from_json(j.dump(), "x");
  EXPECT_EQ(old.loop.since_last_row.better, 0.0);
  EXPECT_EQ(old.loop.since_last_row.better_updates, 0);
  EXPECT_EQ(old.loop.since_last_row.actor_updates, 5);
}

// A row's share of better samples is the mean over the updates that measured it: TD's and the
// delayed steps' (NaN, or no actor update) do not count, and with none it is NaN, not 0.
TEST(RowAccumulator, BetterSampleShareIsTheMeanOverTheUpdatesThatMeasuredIt) {
  const auto stats = [](bool actor, double better) {
    agent::UpdateStats s;
    s.actor_updated = actor;
    s.active_fraction = 1;
    s.better_sample_fraction = better;
    return s;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  RowAccumulator a;
  MetricsRow row;
  a.fill(row);
  EXPECT_TRUE(std::isnan(row.better_sample_fraction));
  a.add(stats(true, 0.25));
  a.add(stats(true, nan));
  a.add(stats(false, 1.0));  // a delayed step: the learner sends NaN, but no actor stat counts
  a.add(stats(true, 0.5));
  a.fill(row);
  EXPECT_EQ(a.better_updates, 2);
  EXPECT_EQ(a.actor_updates, 3);
  EXPECT_DOUBLE_EQ(row.better_sample_fraction, 0.375);
  EXPECT_DOUBLE_EQ(row.active_fraction, 1.0);
  RowAccumulator td;
  td.add(stats(true, nan));
  td.fill(row);
  EXPECT_TRUE(std::isnan(row.better_sample_fraction));
}

}  // namespace
}  // namespace cdacn::train
