// Checkpoints and exact resume (docs/training.md): a run stopped (in-process, by SIGTERM, or killed with
// SIGKILL) and resumed ends with the same metrics.csv and episodes.csv, byte for byte, as one
// run straight through; corrupt, truncated or mismatched checkpoints are clear errors that
// change nothing on disk.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "test_util.hpp"
#include "train/checkpoint.hpp"
#include "train/train_config.hpp"
#include "train/trainer.hpp"

namespace cdacn::train {
namespace {

namespace fs = std::filesystem;

std::string temp_dir() { return cdacn::testing::make_temp_dir("cdacn-ckpt"); }
std::string read(const fs::path& p) { return cdacn::testing::read_file(p); }

// 900 pendulum iterations: episodes of 200 steps, evaluations every 150, so a stop at 430 is
// mid-episode and mid-interval.
TrainConfig small(const std::string& preset_name = "quick") {
  TrainConfig c = preset(preset_name);
  c.run.iterations = 900;
  c.run.eval_every = 150;
  c.run.eval_steps = 60;
  c.replay.warmup = 100;
  c.replay.batch_size = 32;
  c.exploration.random_steps = std::min<std::int64_t>(c.exploration.random_steps, 100);
  c.exploration.eps_decay = 600;
  if (c.learner.target_period > 0) c.learner.target_period = 64;
  c.run.checkpoint_every = 0;
  return c;
}

TrainHooks stop_at(std::int64_t iteration) {
  TrainHooks h;
  h.stop_requested = [iteration](std::int64_t done) { return done == iteration; };
  return h;
}

void expect_same_results(const fs::path& a, const fs::path& b) {
  EXPECT_EQ(read(a / "metrics.csv"), read(b / "metrics.csv"));
  EXPECT_EQ(read(a / "episodes.csv"), read(b / "episodes.csv"));
  EXPECT_FALSE(read(a / "metrics.csv").empty());
}

class Resume : public ::testing::TestWithParam<std::string> {};

TEST_P(Resume, StoppedAndResumedEqualsStraightThrough) {
  const std::string root = temp_dir();
  const TrainConfig c = small(GetParam());
  ASSERT_TRUE(train(c, root + "/straight").finished);

  const auto stopped = train(c, root + "/resumed", stop_at(430));
  EXPECT_FALSE(stopped.finished);
  EXPECT_EQ(stopped.iterations, 430);
  EXPECT_TRUE(fs::exists(root + "/resumed/checkpoint/manifest.json"));
  EXPECT_FALSE(fs::exists(root + "/resumed/model.pt"));
  // Stop once more after resuming, so a resumed run's own checkpoint is also exercised.
  EXPECT_EQ(resume(root + "/resumed", stop_at(700)).iterations, 700);
  const auto done = resume(root + "/resumed");
  EXPECT_TRUE(done.finished);
  EXPECT_EQ(done.iterations, 900);
  expect_same_results(root + "/straight", root + "/resumed");
  EXPECT_TRUE(fs::exists(root + "/resumed/model.pt"));
  EXPECT_FALSE(fs::exists(root + "/resumed/checkpoint"));  // removed once finished
  EXPECT_TRUE(resume(root + "/resumed").already_finished);
  fs::remove_all(root);
}

// The thesis learner (epsilon, hard copies) and TD3 (OU-free Gaussian noise, twin critics,
// smoothing noise from the learner's own RNG, delayed policy, soft updates), DDPG (OU state).
INSTANTIATE_TEST_SUITE_P(Presets, Resume, ::testing::Values("quick", "td3", "ddpg"));

TEST(Resume, PixelRunResumesExactly) {
  const std::string root = temp_dir();
  TrainConfig c = preset("acrobot-pixels");
  c.run.iterations = 120;
  c.run.eval_every = 40;
  c.run.eval_steps = 20;
  c.replay.warmup = 32;
  c.replay.batch_size = 8;
  c.replay.capacity = 500;
  c.exploration.eps_decay = 100;
  c.learner.target_period = 16;
  c.run.threads = 1;
  c.run.checkpoint_every = 50;  // periodic checkpoints too
  ASSERT_TRUE(train(c, root + "/straight").finished);
  EXPECT_FALSE(train(c, root + "/resumed", stop_at(73)).finished);
  ASSERT_TRUE(resume(root + "/resumed").finished);
  expect_same_results(root + "/straight", root + "/resumed");
  fs::remove_all(root);
}

class BadCheckpoint : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = temp_dir();
    run_ = root_ + "/run";
    ASSERT_FALSE(train(small(), run_, stop_at(300)).finished);
    metrics_ = read(fs::path(run_) / "metrics.csv");
  }
  void TearDown() override { fs::remove_all(root_); }

  // Resuming fails with a message containing `fragment`, and metrics.csv is untouched.
  void expect_refused(const std::string& fragment) {
    try {
      resume(run_);
      ADD_FAILURE() << "resume succeeded";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
    EXPECT_EQ(read(fs::path(run_) / "metrics.csv"), metrics_);
    EXPECT_FALSE(fs::exists(fs::path(run_) / "model.pt"));
  }
  fs::path ckpt(const std::string& name) const { return fs::path(run_) / "checkpoint" / name; }

  std::string root_, run_, metrics_;
};

TEST_F(BadCheckpoint, TruncatedReplay) {
  fs::resize_file(ckpt("replay.bin"), fs::file_size(ckpt("replay.bin")) / 2);
  expect_refused("truncated");
}

TEST_F(BadCheckpoint, CorruptStateWithTheRightSize) {
  std::string bytes = read(ckpt("state.pt"));
  for (std::size_t i = 0; i < bytes.size(); i += 97) bytes[i] = static_cast<char>(~bytes[i]);
  std::ofstream(ckpt("state.pt"), std::ios::binary) << bytes;
  expect_refused("cannot load");
}

TEST_F(BadCheckpoint, MissingManifest) {
  fs::remove(ckpt("manifest.json"));
  expect_refused("incomplete");
}

TEST_F(BadCheckpoint, ConfigurationChanged) {
  // Another network (separate instead of consolidated) in config.toml than in the checkpoint.
  std::string cfg = read(fs::path(run_) / "config.toml");
  const auto at = cfg.find("consolidated = true");
  ASSERT_NE(at, std::string::npos);
  cfg.replace(at, 19, "consolidated = false");
  std::ofstream(fs::path(run_) / "config.toml") << cfg;
  expect_refused("another configuration");
}

TEST_F(BadCheckpoint, ACheckpointFromBeforeANewKeyStillResumes) {
  // A checkpoint written before run.channels_last and run.precision existed lacks them in its
  // copy of the config; they take their defaults, so it still belongs to this run.
  std::string progress = read(ckpt("progress.json"));
  for (const std::string key : {"channels_last = true\\n", "precision = \\\"fp32\\\"\\n"}) {
    const auto at = progress.find(key);
    ASSERT_NE(at, std::string::npos) << key << " in " << progress.substr(0, 400);
    progress.erase(at, key.size());
  }
  std::ofstream(ckpt("progress.json")) << progress;
  auto manifest = nlohmann::json::parse(read(ckpt("manifest.json")));  // its size changed
  manifest["files"]["progress.json"] = progress.size();
  std::ofstream(ckpt("manifest.json")) << manifest.dump(1) << '\n';
  const std::string straight = root_ + "/straight";
  ASSERT_TRUE(train(small(), straight).finished);
  ASSERT_TRUE(resume(run_).finished);
  expect_same_results(straight, run_);
}

// Deletes `key` (as it appears in the text) from a checkpoint's progress.json and fixes the
// manifest's size for it.
void erase_from_progress(const fs::path& checkpoint, const std::string& key) {
  std::string progress = read(checkpoint / "progress.json");
  const auto at = progress.find(key);
  ASSERT_NE(at, std::string::npos) << key;
  progress.erase(at, key.size());
  std::ofstream(checkpoint / "progress.json") << progress;
  auto manifest = nlohmann::json::parse(read(checkpoint / "manifest.json"));
  manifest["files"]["progress.json"] = progress.size();
  std::ofstream(checkpoint / "manifest.json") << manifest.dump(1) << '\n';
}

// A run made before agent.torso_update existed (its config.toml and checkpoint lack the key)
// could only have been "summed": it resumes as "summed", exactly.
TEST(Resume, ARunFromBeforeTheTorsoUpdateKeyResumesAsSummed) {
  const std::string root = temp_dir();
  TrainConfig c = small();
  c.learner.torso_update = agent::TorsoUpdate::Summed;
  ASSERT_TRUE(train(c, root + "/straight").finished);
  const fs::path run = root + "/old";
  ASSERT_FALSE(train(c, run.string(), stop_at(430)).finished);
  std::string cfg = read(run / "config.toml");
  const std::string line = "torso_update = \"summed\"\n";
  ASSERT_NE(cfg.find(line), std::string::npos);
  cfg.erase(cfg.find(line), line.size());
  std::ofstream(run / "config.toml") << cfg;
  erase_from_progress(run / "checkpoint", "torso_update = \\\"summed\\\"\\n");
  EXPECT_EQ(load_recorded_config((run / "config.toml").string()).learner.torso_update,
            agent::TorsoUpdate::Summed);
  ASSERT_TRUE(resume(run.string()).finished);
  expect_same_results(root + "/straight", run);
  // A default run is "two-adam", so its results differ.
  ASSERT_TRUE(train(small(), root + "/two-adam").finished);
  EXPECT_NE(read(root + "/two-adam/metrics.csv"), read(run / "metrics.csv"));
  fs::remove_all(root);
}

// Never a silent change of mode: a checkpoint that can only be "summed" does not resume a run
// whose config.toml says "two-adam".
TEST_F(BadCheckpoint, ASummedCheckpointUnderATwoAdamConfig) {
  erase_from_progress(fs::path(run_) / "checkpoint", "torso_update = \\\"two-adam\\\"\\n");
  expect_refused("another configuration");
}

TEST_F(BadCheckpoint, CheckpointOfAnotherEnvironment) {
  const std::string other = root_ + "/other";
  TrainConfig c = small();
  c.run.env = "acrobot";
  ASSERT_FALSE(train(c, other, stop_at(50)).finished);
  fs::remove_all(fs::path(run_) / "checkpoint");
  fs::copy(fs::path(other) / "checkpoint", fs::path(run_) / "checkpoint");
  expect_refused("another configuration");
}

TEST(Resume, MissingOrNonRunDirectory) {
  const std::string root = temp_dir();
  EXPECT_THROW(resume(root + "/nowhere"), Error);
  EXPECT_THROW(resume(root), Error);  // exists, no config.toml
  fs::remove_all(root);
}

TEST(Checkpoint, SwapKeepsTheOldOneUntilTheNewOneIsComplete) {
  const fs::path root = temp_dir();
  EXPECT_FALSE(find_checkpoint(root).has_value());
  write_checkpoint(root, [](const fs::path& d) { std::ofstream(d / "a.txt") << "one"; });
  ASSERT_TRUE(find_checkpoint(root).has_value());
  EXPECT_EQ(read(*find_checkpoint(root) / "a.txt"), "one");
  // A fill that fails leaves the previous checkpoint in place.
  EXPECT_THROW(write_checkpoint(root, [](const fs::path& d) {
                 std::ofstream(d / "a.txt") << "two";
                 throw Error("disk full");
               }),
               Error);
  EXPECT_EQ(read(*find_checkpoint(root) / "a.txt"), "one");
  // Killed mid-swap: only checkpoint.old is left; it is still found.
  fs::rename(root / "checkpoint", root / "checkpoint.old");
  EXPECT_EQ(read(*find_checkpoint(root) / "a.txt"), "one");
  remove_checkpoints(root);
  EXPECT_FALSE(find_checkpoint(root).has_value());
  fs::remove_all(root);
}

// The real binary: SIGKILL in the middle (the last periodic checkpoint is used) and SIGTERM
// (a checkpoint is written at once, exit status 128 + 15).
std::string quick_args(const std::string& out) {
  return "--preset quick --set run.iterations=2500 --set run.eval_every=250 "
         "--set run.eval_steps=100 --set run.checkpoint_every=300 --out " + out;
}

// `env` is put before the command ("CDACN_PAUSE_AT=... ").
pid_t spawn(const std::string& args, const std::string& log, const std::string& env = "") {
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string cmd = env + "exec " + CDACN_BINARY + " train " + args + " >" + log +
                            " 2>&1";
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return pid;
}

void wait_for(const fs::path& p) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  while (!fs::exists(p) && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(fs::exists(p)) << p;
}

int run_cli(const std::string& args) {
  const int rc = std::system((std::string(CDACN_BINARY) + " " + args + " >/dev/null 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(ResumeCli, KilledOrTerminatedRunsResumeToTheSameResult) {
  const std::string root = temp_dir();
  ASSERT_EQ(run_cli("train " + quick_args(root + "/straight")), 0);

  const pid_t killed = spawn(quick_args(root + "/killed"), root + "/killed.log");
  wait_for(root + "/killed/checkpoint/manifest.json");
  kill(killed, SIGKILL);
  int st = 0;
  waitpid(killed, &st, 0);
  ASSERT_TRUE(WIFSIGNALED(st)) << "the run finished before it could be killed";
  EXPECT_EQ(run_cli("train --resume " + root + "/killed"), 0);
  expect_same_results(root + "/straight", root + "/killed");

  // SIGTERM at a known moment: the run waits after iteration 1,234 (CDACN_PAUSE_AT) until the
  // signal arrives, so it cannot finish first.
  const std::string marker = root + "/term.paused";
  const pid_t term = spawn(quick_args(root + "/term"), root + "/term.log",
                           "CDACN_PAUSE_AT=1234:" + marker + " ");
  wait_for(marker);
  kill(term, SIGTERM);
  waitpid(term, &st, 0);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 128 + SIGTERM);
  EXPECT_NE(read(root + "/term.log").find("stopped at iteration 1234"), std::string::npos)
      << read(root + "/term.log");
  EXPECT_NE(read(root + "/term.log").find("--resume"), std::string::npos);
  EXPECT_EQ(nlohmann::json::parse(read(root + "/term/checkpoint/progress.json"))["iteration"], 1234);
  EXPECT_EQ(run_cli("train --resume " + root + "/term"), 0);
  expect_same_results(root + "/straight", root + "/term");

  EXPECT_EQ(run_cli("train --resume " + root + "/nowhere"), 2);
  EXPECT_EQ(run_cli("train --resume " + root + "/term --preset td3"), 2);  // exclusive
  fs::remove_all(root);
}

}  // namespace
}  // namespace cdacn::train
