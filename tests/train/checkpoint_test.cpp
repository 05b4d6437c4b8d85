// Checkpoints and exact resume (docs/training.md): a run stopped (in-process, by SIGTERM, or killed
// with SIGKILL) and resumed ends with the same metrics.csv and episodes.csv, byte for byte, as one
// run straight through; corrupt, truncated or mismatched checkpoints are clear errors that
// change nothing on disk.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "core/error.hpp"
#include "core/hash.hpp"
#include "core/run_lock.hpp"
#include "nn/dense.hpp"
#include "test_util.hpp"
#include "train/checkpoint.hpp"
#include "train/config_file.hpp"
#include "train/evaluation.hpp"
#include "train/presets.hpp"
#include "train/tensorboard.hpp"
#include "train/train_config.hpp"
#include "train/trainer.hpp"
#include "train_util.hpp"

namespace cdacn::train {
namespace {

namespace fs = std::filesystem;

std::string read(const fs::path& p) { return cdacn::testing::read_file(p); }

// 900 pendulum iterations: episodes of 200 steps, evaluations every 150, so a stop at 430 is
// mid-episode and mid-interval.
TrainConfig small(const std::string& preset_name = "quick") {
  return cdacn::testing::short_run({.iterations = 900,
                                    .eval_every = 150,
                                    .eval_steps = 60,
                                    .warmup = 100,
                                    .batch_size = 32,
                                    .eps_decay = 600,
                                    .target_period = 64,
                                    .random_steps_cap = 100,
                                    .checkpoint_every = 0},
                                   preset_name);
}

TrainHooks stop_at(std::int64_t iteration) {
  TrainHooks h;
  h.stop_requested = [iteration](std::int64_t done) { return done == iteration; };
  return h;
}

// The event file agrees with metrics.csv (train/tensorboard.hpp): complete, the version event
// and one event per row, each the one its row implies (a repair finds nothing to change).
void expect_events_agree(const fs::path& run) {
  const std::string events = read(run / kEventFileName);
  const auto records = tensorboard::read_tfrecords(events);
  const std::string metrics = read(run / "metrics.csv");
  EXPECT_EQ(records.data.size(), std::count(metrics.begin(), metrics.end(), '\n')) << run;
  EXPECT_EQ(records.ends.empty() ? 0 : records.ends.back(), events.size()) << run;
  { EventLog repair(run, true); }
  EXPECT_EQ(read(run / kEventFileName), events) << run;
}

void expect_same_results(const fs::path& a, const fs::path& b) {
  EXPECT_EQ(read(a / "metrics.csv"), read(b / "metrics.csv"));
  EXPECT_EQ(read(a / "episodes.csv"), read(b / "episodes.csv"));
  EXPECT_FALSE(read(a / "metrics.csv").empty());
  expect_events_agree(b);
}

// After a deliberate edit of a checkpoint file, records its new size and SHA-256 in the
// manifest, as a consistent (but wrong) checkpoint would have it.
void reseal(const fs::path& checkpoint, const std::string& name) {
  auto manifest = nlohmann::json::parse(read(checkpoint / "manifest.json"));
  manifest["files"][name] = {{"bytes", fs::file_size(checkpoint / name)},
                             {"sha256", sha256_file(checkpoint / name)}};
  std::ofstream(checkpoint / "manifest.json") << manifest.dump(1) << '\n';
}

// What a checkpoint of a binary from before the manifest's checksums looks like: a version 1
// manifest (sizes only) and a progress.json without the logs' SHA-256.
void to_version_one(const fs::path& checkpoint) {
  auto progress = nlohmann::json::parse(read(checkpoint / "progress.json"));
  progress.erase("files_sha256");
  std::ofstream(checkpoint / "progress.json") << progress.dump() << '\n';
  nlohmann::json sizes = nlohmann::json::object();
  for (const auto& e : fs::directory_iterator(checkpoint))
    if (e.path().filename() != "manifest.json") sizes[e.path().filename().string()] = e.file_size();
  std::ofstream(checkpoint / "manifest.json")
      << nlohmann::json{{"format", "cdacn-checkpoint"}, {"version", 1}, {"files", sizes}}.dump(1);
}

class Resume : public ::testing::TestWithParam<std::string> {};

TEST_P(Resume, StoppedAndResumedEqualsStraightThrough) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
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
}

// The thesis learner (epsilon, hard copies) and TD3 (OU-free Gaussian noise, twin critics,
// smoothing noise from the learner's own RNG, delayed policy, soft updates), DDPG (OU state).
INSTANTIATE_TEST_SUITE_P(Presets, Resume, ::testing::Values("quick", "td3", "ddpg"));

TEST(Resume, PixelRunResumesExactly) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
  TrainConfig c = cdacn::testing::short_run({.iterations = 120,
                                             .eval_every = 40,
                                             .eval_steps = 20,
                                             .warmup = 32,
                                             .batch_size = 8,
                                             .eps_decay = 100,
                                             .target_period = 16,
                                             .checkpoint_every = 50},  // periodic ones too
                                            "acrobot-pixels");
  c.replay.capacity = 500;
  c.run.threads = 1;
  ASSERT_TRUE(train(c, root + "/straight").finished);
  EXPECT_FALSE(train(c, root + "/resumed", stop_at(73)).finished);
  ASSERT_TRUE(resume(root + "/resumed").finished);
  expect_same_results(root + "/straight", root + "/resumed");
}

class BadCheckpoint : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = tmp_.path().string();
    run_ = root_ + "/run";
    ASSERT_FALSE(train(small(), run_, stop_at(300)).finished);
    metrics_ = read(fs::path(run_) / "metrics.csv");
  }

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

  const cdacn::testing::TempDir tmp_{"cdacn-ckpt"};  // removed however the test ends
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
  expect_refused("does not match its SHA-256");
  // Even with a manifest that agrees, LibTorch's refusal is a one-line error.
  reseal(fs::path(run_) / "checkpoint", "state.pt");
  expect_refused("cannot load");
}

// One flipped byte anywhere in any file of the checkpoint is found before anything is loaded
// (LibTorch does not verify its zip checksums; progress.json can stay valid JSON).
TEST_F(BadCheckpoint, AByteFlippedInAnyFileIsRejected) {
  for (const std::string name : {"state.pt", "replay.bin", "progress.json", "manifest.json"}) {
    const std::string original = read(ckpt(name));
    for (const double where : {0.0, 0.013, 0.5, 0.77, 0.999}) {
      std::string bytes = original;
      const auto at = static_cast<std::size_t>(where * static_cast<double>(bytes.size() - 1));
      bytes[at] = static_cast<char>(bytes[at] ^ 0x10);
      std::ofstream(ckpt(name), std::ios::binary) << bytes;
      SCOPED_TRACE(name + " byte " + std::to_string(at));
      expect_refused(name == "manifest.json" ? "checkpoint" : "does not match its SHA-256");
    }
    std::ofstream(ckpt(name), std::ios::binary) << original;
  }
  ASSERT_TRUE(resume(run_).finished);  // the restored checkpoint is whole again
}

// Files of a checkpoint of the same configuration taken at another moment: each swap is found.
TEST_F(BadCheckpoint, FilesSwappedInFromAnotherRunAreRejected) {
  const std::string other = root_ + "/other";
  ASSERT_FALSE(train(small(), other, stop_at(450)).finished);
  for (const std::string name : {"state.pt", "replay.bin", "progress.json"}) {
    const std::string mine = read(ckpt(name));
    fs::copy_file(fs::path(other) / "checkpoint" / name, ckpt(name),
                  fs::copy_options::overwrite_existing);
    SCOPED_TRACE(name);
    expect_refused("checkpoint");
    std::ofstream(ckpt(name), std::ios::binary) << mine;
  }
}

// Valid JSON, resealed, but not a state this run can be in: each field is checked.
TEST_F(BadCheckpoint, ProgressFieldsOutsideTheRunAreRejected) {
  const std::string original = read(ckpt("progress.json"));
  const auto edit = [&](const std::function<void(nlohmann::json&)>& change) {
    auto j = nlohmann::json::parse(original);
    change(j);
    std::ofstream(ckpt("progress.json")) << j.dump() << '\n';
    reseal(fs::path(run_) / "checkpoint", "progress.json");
  };
  edit([](nlohmann::json& j) { j["iteration"] = 1'000'000'000'000LL; });
  expect_refused("inconsistent: iteration");
  edit([](nlohmann::json& j) { j["iteration"] = 900; });  // the last one: never checkpointed
  expect_refused("inconsistent: iteration");
  edit([](nlohmann::json& j) { j["eval_index"] = j["eval_index"].get<int>() + 1; });
  expect_refused("inconsistent: eval_index");
  edit([](nlohmann::json& j) { j["episode_count"] = j["episode_count"].get<int>() + 1; });
  expect_refused("episodes.csv does not hold");
  edit([](nlohmann::json& j) { j["learner_updates"] = -1; });
  expect_refused("inconsistent: learner_updates");
  edit([](nlohmann::json& j) { j["episode_actions"].push_back({0.5}); });
  expect_refused("inconsistent: episode_actions");
  edit([](nlohmann::json& j) { j["episode_actions"][0][0] = 7.0; });
  expect_refused("outside [-1, 1]");
  edit([](nlohmann::json& j) { j["agent_rng"] = {0, 0, 0, 0}; });
  expect_refused("all zeros");
  edit([](nlohmann::json& j) { j["files"]["metrics.csv"] = 3; });
  expect_refused("metrics.csv does not hold");
  // The share of better samples: counted over at most the actor's updates, its sum a share.
  edit([](nlohmann::json& j) {
    j["accumulator_better"][1] = j["accumulator"][5].get<std::int64_t>() + 1;
  });
  expect_refused("inconsistent: accumulator better updates");
  edit([](nlohmann::json& j) { j["accumulator_better"] = {-0.5, 0}; });
  expect_refused("inconsistent: accumulator_better's sum is outside [0, its update count]");
  edit([](nlohmann::json& j) { j["accumulator_better"] = {nullptr, 0}; });
  expect_refused("malformed");
  // An owed evaluation (a stop during it) is counted only once it ran, and only exists at an
  // evaluation's iteration.
  edit([](nlohmann::json& j) { j["evaluation_pending"] = true; });
  expect_refused("inconsistent: eval_index");
  edit([](nlohmann::json& j) {
    j["evaluation_pending"] = true;
    j["iteration"] = 301;
  });
  expect_refused("inconsistent: evaluation_pending at iteration 301, which has no evaluation");
  edit([](nlohmann::json& j) { j["evaluation_pending"] = "yes"; });
  expect_refused("malformed");
  // A file outside the run named in "files": refused, and never truncated.
  const std::string outside = root_ + "/outside.txt";
  std::ofstream(outside) << "precious";
  edit([&](nlohmann::json& j) { j["files"][outside] = 0; });
  expect_refused("\"files\" must name");
  edit([&](nlohmann::json& j) {
    j["files"].erase("timing.csv");
    j["files"]["../timing.csv"] = 0;
  });
  expect_refused("\"files\" must name");
  EXPECT_EQ(read(outside), "precious");
  std::ofstream(ckpt("progress.json")) << original;
  reseal(fs::path(run_) / "checkpoint", "progress.json");
  ASSERT_TRUE(resume(run_).finished);
}

// A checkpoint written before checksums existed (manifest version 1: sizes only) resumes.
TEST_F(BadCheckpoint, AVersionOneManifestStillResumesCheckedBySize) {
  auto manifest = nlohmann::json::parse(read(ckpt("manifest.json")));
  EXPECT_EQ(manifest["version"], 2);
  nlohmann::json sizes = nlohmann::json::object();
  for (const auto& [name, entry] : manifest["files"].items()) sizes[name] = entry["bytes"];
  // A version 2 checkpoint's manifest rewritten as version 1: never downgraded.
  std::ofstream(ckpt("manifest.json"))
      << nlohmann::json{{"format", "cdacn-checkpoint"}, {"version", 1}, {"files", sizes}}.dump(1);
  expect_refused("the manifest was rewritten; refusing to skip its checks");
  // A real version 1 checkpoint (an older binary's) is checked by size.
  to_version_one(fs::path(run_) / "checkpoint");
  fs::resize_file(ckpt("replay.bin"), fs::file_size(ckpt("replay.bin")) - 1);
  expect_refused("truncated");
  std::ofstream(ckpt("manifest.json"))
      << nlohmann::json{{"format", "cdacn-checkpoint"}, {"version", 7}, {"files", sizes}}.dump(1);
  expect_refused("unsupported version");
}

TEST(Resume, AVersionOneCheckpointResumesExactly) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
  ASSERT_TRUE(train(small(), root + "/straight").finished);
  const fs::path run = root + "/old";
  ASSERT_FALSE(train(small(), run.string(), stop_at(430)).finished);
  to_version_one(run / "checkpoint");
  ASSERT_TRUE(resume(run.string()).finished);
  expect_same_results(root + "/straight", run);
}

// A digit changed inside the rows the checkpoint covers (same length, same line count): the
// logs' SHA-256 in progress.json refuses it, and the file is left as it was.
TEST_F(BadCheckpoint, ARowEditedInsideTheCheckpointedLogs) {
  std::string edited = metrics_;
  const auto digit = edited.find_first_of("123456789", edited.find('\n') + 1);
  ASSERT_NE(digit, std::string::npos);
  edited[digit] = edited[digit] == '9' ? '8' : static_cast<char>(edited[digit] + 1);
  std::ofstream(fs::path(run_) / "metrics.csv", std::ios::binary) << edited;
  const std::string msg = cdacn::testing::error_of([&] { resume(run_); });
  EXPECT_NE(msg.find("metrics.csv differs from the rows the checkpoint recorded"),
            std::string::npos)
      << msg;
  EXPECT_EQ(read(fs::path(run_) / "metrics.csv"), edited);
  std::ofstream(fs::path(run_) / "metrics.csv", std::ios::binary) << metrics_;
  ASSERT_TRUE(resume(run_).finished);
}

// run.learner = auto picks the fused learner: the checkpoint records the backend the run trained
// with, and the resume keeps it (a run started before the fused learner applied, or moved across
// builds, must not switch its arithmetic halfway).
TEST_F(BadCheckpoint, AnAutoRunResumesWithTheLearnerItTrainedWith) {
  const std::string original = read(ckpt("progress.json"));
  auto j = nlohmann::json::parse(original);
  ASSERT_TRUE(j.contains("learner"));
  EXPECT_EQ(j["learner"], "fused");
  const auto write_learner = [&](const std::string& name) {
    j["learner"] = name;
    std::ofstream(ckpt("progress.json")) << j.dump() << '\n';
    reseal(fs::path(run_) / "checkpoint", "progress.json");
  };
  write_learner("auto");
  expect_refused("learner 'auto' is not a learner backend");
  // A run that auto started on LibTorch's path (before the fused learner applied to it) resumes
  // on LibTorch's path.
  write_learner("libtorch");
  ASSERT_TRUE(resume(run_).finished);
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
  reseal(fs::path(run_) / "checkpoint", "progress.json");  // its size changed
  const std::string straight = root_ + "/straight";
  ASSERT_TRUE(train(small(), straight).finished);
  ASSERT_TRUE(resume(run_).finished);
  expect_same_results(straight, run_);
}

// Deletes `key` (as it appears in the text) from a checkpoint's progress.json and fixes the
// manifest's size and checksum for it.
void erase_from_progress(const fs::path& checkpoint, const std::string& key) {
  std::string progress = read(checkpoint / "progress.json");
  const auto at = progress.find(key);
  ASSERT_NE(at, std::string::npos) << key;
  progress.erase(at, key.size());
  std::ofstream(checkpoint / "progress.json") << progress;
  reseal(checkpoint, "progress.json");
}

// A run made before agent.torso_update existed (its config.toml and checkpoint lack the key)
// could only have been "summed": it resumes as "summed", exactly.
TEST(Resume, ARunFromBeforeTheTorsoUpdateKeyResumesAsSummed) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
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
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
  EXPECT_THROW(resume(root + "/nowhere"), Error);
  EXPECT_THROW(resume(root), Error);  // exists, no config.toml
}

TEST(Checkpoint, SwapKeepsTheOldOneUntilTheNewOneIsComplete) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const fs::path root = tmp.path();
  EXPECT_FALSE(find_checkpoint(root).has_value());
  const auto fill_with = [](const std::string& text) {
    return [text](const fs::path& d) {
      for (const char* name : kCheckpointFiles) std::ofstream(d / name) << text;
    };
  };
  write_checkpoint(root, fill_with("one"));
  ASSERT_TRUE(find_checkpoint(root).has_value());
  EXPECT_EQ(read(*find_checkpoint(root) / "state.pt"), "one");
  // A fill that fails leaves the previous checkpoint in place and no partial one.
  EXPECT_THROW(write_checkpoint(root,
                                [](const fs::path& d) {
                                  std::ofstream(d / "state.pt") << "two";
                                  throw Error("disk full");
                                }),
               Error);
  EXPECT_EQ(read(*find_checkpoint(root) / "state.pt"), "one");
  EXPECT_FALSE(fs::exists(root / "checkpoint.tmp"));
  // A manifest that lacks one of the parts is not a checkpoint.
  write_checkpoint(root, [](const fs::path& d) { std::ofstream(d / "state.pt") << "x"; });
  EXPECT_NE(cdacn::testing::error_of([&] { find_checkpoint(root); }).find("does not list"),
            std::string::npos);
  write_checkpoint(root, fill_with("one"));
  // Killed mid-swap: only checkpoint.old is left; it is still found.
  fs::rename(root / "checkpoint", root / "checkpoint.old");
  EXPECT_EQ(read(*find_checkpoint(root) / "state.pt"), "one");
  remove_checkpoints(root);
  EXPECT_FALSE(find_checkpoint(root).has_value());
}

// The real binary: SIGKILL in the middle (the last periodic checkpoint is used) and SIGTERM
// (a checkpoint is written at once, exit status 128 + 15).
std::string quick_args(const std::string& out) {
  return "--preset quick --set run.iterations=2500 --set run.eval_every=250 "
         "--set run.eval_steps=100 --set run.checkpoint_every=300 --out " +
         out;
}

// `env` is put before the command ("CDACN_PAUSE_AT=... ").
pid_t spawn(const std::string& args, const std::string& log, const std::string& env = "") {
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string cmd = env + "exec " + CDACN_BINARY + " train " + args + " >" + log + " 2>&1";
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

int run_cli(const std::string& args, const std::string& log = "/dev/null") {
  const int rc =
      std::system((std::string(CDACN_BINARY) + " " + args + " >" + log + " 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string first_line(const std::string& text) { return text.substr(0, text.find('\n')); }

TEST(ResumeCli, KilledOrTerminatedRunsResumeToTheSameResult) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
  ASSERT_EQ(run_cli("train " + quick_args(root + "/straight")), 0);

  const pid_t killed = spawn(quick_args(root + "/killed"), root + "/killed.log");
  wait_for(root + "/killed/checkpoint/manifest.json");
  kill(killed, SIGKILL);
  int st = 0;
  waitpid(killed, &st, 0);
  ASSERT_TRUE(WIFSIGNALED(st)) << "the run finished before it could be killed";
  const auto killed_at =
      nlohmann::json::parse(read(root + "/killed/checkpoint/progress.json"))["iteration"]
          .get<std::int64_t>();
  EXPECT_EQ(run_cli("train --resume " + root + "/killed", root + "/resumed.log"), 0);
  expect_same_results(root + "/straight", root + "/killed");
  // Its log's first line says where it picked up.
  EXPECT_EQ(
      first_line(read(root + "/resumed.log")),
      "cdacn train: resuming C-DACN-G on pendulum (state), from its checkpoint at iteration " +
          std::to_string(killed_at) + " of 2500, output " + root + "/killed")
      << read(root + "/resumed.log");

  // SIGTERM at a known moment: the run waits after iteration 1,234 (CDACN_PAUSE_AT) until the
  // signal arrives, so it cannot finish first.
  const std::string marker = root + "/term.paused";
  const pid_t term =
      spawn(quick_args(root + "/term"), root + "/term.log", "CDACN_PAUSE_AT=1234:" + marker + " ");
  wait_for(marker);
  kill(term, SIGTERM);
  waitpid(term, &st, 0);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 128 + SIGTERM);
  EXPECT_NE(read(root + "/term.log").find("stopped at iteration 1234"), std::string::npos)
      << read(root + "/term.log");
  EXPECT_NE(read(root + "/term.log").find("--resume"), std::string::npos);
  EXPECT_EQ(nlohmann::json::parse(read(root + "/term/checkpoint/progress.json"))["iteration"],
            1234);
  EXPECT_EQ(run_cli("train --resume " + root + "/term"), 0);
  expect_same_results(root + "/straight", root + "/term");

  EXPECT_EQ(run_cli("train --resume " + root + "/nowhere"), 2);
  EXPECT_EQ(run_cli("train --resume " + root + "/term --preset td3"), 2);  // exclusive
}

// SIGINT and SIGTERM are blocked in every thread of a running `cdacn train`, workers included,
// and taken only where the loop asks (docs/training.md, "When a run crashes"): a stop signal
// delivered inside a oneDNN matmul corrupted the heap. Read from /proc at a pause, at 2 threads.
std::uint64_t blocked_signals(const fs::path& task_status) {
  std::istringstream in(read(task_status));
  for (std::string line; std::getline(in, line);)
    if (line.rfind("SigBlk:", 0) == 0) return std::stoull(line.substr(7), nullptr, 16);
  ADD_FAILURE() << "no SigBlk line in " << task_status;
  return 0;
}

TEST(ResumeCli, EveryThreadOfARunBlocksTheStopSignals) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
  const std::string marker = root + "/paused";
  const pid_t pid = spawn(quick_args(root + "/run") + " --set run.threads=2", root + "/log",
                          "CDACN_PAUSE_AT=600:" + marker + " ");
  wait_for(marker);
  const std::uint64_t stops = (1ull << (SIGINT - 1)) | (1ull << (SIGTERM - 1));
  int threads = 0;
  for (const auto& task : fs::directory_iterator("/proc/" + std::to_string(pid) + "/task")) {
    ++threads;
    EXPECT_EQ(blocked_signals(task.path() / "status") & stops, stops)
        << "thread " << task.path().filename() << " can take a stop signal mid-update";
  }
  EXPECT_GE(threads, 2) << "the run at 2 threads has no worker thread to check";
  kill(pid, SIGTERM);
  int st = 0;
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFEXITED(st)) << read(root + "/log");
  EXPECT_EQ(WEXITSTATUS(st), 128 + SIGTERM);
}

// ---- A full disk (docs/training.md, "What a checkpoint guarantees") ----
// The run is on a small tmpfs that fills up at a chosen iteration; each failure is one Error
// with the system's reason, nothing is reported done, and the run resumes, after space is
// freed, to the results of a run straight through. checkpoint_every = 350 and 950 iterations
// put a checkpoint (350, 700), an evaluation (every 150), an episode end (every 200) and the
// model (950) each on an iteration of its own.
TrainConfig on_disk() {
  TrainConfig c = small();
  c.run.iterations = 950;
  c.run.checkpoint_every = 350;
  return c;
}

TrainHooks fill_when(cdacn::testing::SmallDisk& disk, std::int64_t at) {
  TrainHooks h;
  h.on_iteration = [&disk, at](std::int64_t done, agent::Learner&, const agent::TrainBatch*) {
    if (done == at) disk.fill();
  };
  return h;
}

class FullDisk : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    straight_tmp_ = std::make_unique<cdacn::testing::TempDir>("cdacn-ckpt");
    straight_root_ = straight_tmp_->path().string();
    ASSERT_TRUE(train(on_disk(), straight_root_ + "/straight").finished);
  }
  static void TearDownTestSuite() { straight_tmp_.reset(); }

  // Trains on a disk that fills at `at`; expects an Error naming `fragment` and the reason;
  // frees the space, resumes and compares with the straight run.
  void expect_failure_then_resume(std::int64_t at, const std::string& fragment,
                                  bool checkpoint_kept, const TrainConfig& config = on_disk(),
                                  const std::string& straight = straight_root_ + "/straight") {
    cdacn::testing::SmallDisk disk(64 << 20);
    if (!disk.mounted()) GTEST_SKIP() << disk.skip_reason();
    const std::string run = disk.file("run");
    const std::string msg =
        cdacn::testing::error_of([&] { train(config, run, fill_when(disk, at)); });
    EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
    EXPECT_NE(msg.find("No space left on device"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos);
    EXPECT_FALSE(fs::exists(fs::path(run) / "model.pt"));
    EXPECT_FALSE(fs::exists(fs::path(run) / "checkpoint.tmp"));
    EXPECT_EQ(find_checkpoint(run).has_value(), checkpoint_kept);
    disk.free_up();
    ASSERT_TRUE(resume(run).finished);
    expect_same_results(straight, run);
    EXPECT_NO_THROW(load_run(run));
  }

  static std::unique_ptr<cdacn::testing::TempDir> straight_tmp_;
  static std::string straight_root_;
};
std::unique_ptr<cdacn::testing::TempDir> FullDisk::straight_tmp_;
std::string FullDisk::straight_root_;

TEST_F(FullDisk, WhileWritingConfig) {
  cdacn::testing::SmallDisk disk(64 << 20);
  if (!disk.mounted()) GTEST_SKIP() << disk.skip_reason();
  disk.fill();
  const std::string run = disk.file("run");
  const std::string msg = cdacn::testing::error_of([&] { train(on_disk(), run); });
  EXPECT_NE(msg.find("config.toml': No space left on device"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(fs::path(run) / "config.toml"));
  // The directory holds only its lock file, so the same command works once there is space.
  for (const auto& e : fs::directory_iterator(run))
    EXPECT_EQ(e.path().filename(), RunLock::kFileName) << e.path();
  disk.free_up();
  ASSERT_TRUE(train(on_disk(), run).finished);
  expect_same_results(straight_root_ + "/straight", run);
}

// On a full tmpfs an append inside the file's last page still succeeds; only a row that needs
// a new page fails. With an evaluation every 10 iterations metrics.csv passes 4096 bytes
// within the run: the disk fills just before the row that crosses it.
TEST_F(FullDisk, WhileWritingAMetricsRow) {
  TrainConfig c = on_disk();
  c.run.eval_every = 10;
  const std::string straight = straight_root_ + "/every10";
  if (!fs::exists(straight)) {
    ASSERT_TRUE(train(c, straight).finished);
  }
  const std::string metrics = read(fs::path(straight) / "metrics.csv");
  ASSERT_GT(metrics.size(), 4096u);
  const auto line_start = metrics.rfind('\n', 4095) + 1;  // the row that crosses the page
  const std::int64_t crossing = std::stoll(metrics.substr(line_start));
  ASSERT_GT(crossing, 350);  // after the first checkpoint
  expect_failure_then_resume(crossing - 1, "metrics.csv': No space left on device", true, c,
                             straight);
}

TEST_F(FullDisk, WhileWritingTheFirstCheckpoint) {
  expect_failure_then_resume(350, "no checkpoint at iteration 350", false);
}

TEST_F(FullDisk, WhileWritingACheckpointTheLastOneIsKept) {
  expect_failure_then_resume(700, "no checkpoint at iteration 700", true);
}

TEST_F(FullDisk, WhileWritingTheModel) { expect_failure_then_resume(950, "model.pt", true); }

// ---- A stop during an evaluation (TrainHooks::interrupt_requested) ----
// A stop request that comes while an evaluation runs cuts it short; the checkpoint owes that
// evaluation and the resume runs it first: the logs equal a straight run's, whether the stop
// came in a middle evaluation, in the last iteration's or in the untrained policy's.
class StopInEvaluation : public ::testing::TestWithParam<std::int64_t> {};

TEST_P(StopInEvaluation, ResumesToTheStraightRunsLogs) {
  const std::int64_t at = GetParam();
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  TrainConfig c = small();
  c.run.eval_steps = 3 * kInterruptCheckSteps + 5;  // asked three times per evaluation
  ASSERT_TRUE(train(c, (tmp.path() / "straight").string()).finished);
  const std::string run = (tmp.path() / "run").string();
  bool signalled = false;
  int asked = 0;
  TrainHooks h;
  h.on_iteration = [&](std::int64_t done, agent::Learner&, const agent::TrainBatch*) {
    if (done == at) signalled = true;  // the signal lands just before this evaluation
  };
  h.on_start = [&](std::int64_t from) {
    EXPECT_EQ(from, 0);
    signalled = at == 0;
  };
  h.interrupt_requested = [&] {
    ++asked;
    return signalled;
  };
  const TrainOutcome stopped = train(c, run, h);
  EXPECT_FALSE(stopped.finished);
  EXPECT_EQ(stopped.iterations, at);
  const std::string metrics = read(fs::path(run) / "metrics.csv");
  const auto rows = std::count(metrics.begin(), metrics.end(), '\n') - 1;
  EXPECT_EQ(rows, at == 0 ? 0 : at / c.run.eval_every);  // the cut evaluation has no row
  if (at == 0) {
    EXPECT_FALSE(fs::exists(fs::path(run) / "checkpoint"));  // nothing to keep
  } else {
    const std::string progress = read(fs::path(run) / "checkpoint" / "progress.json");
    EXPECT_NE(progress.find("\"evaluation_pending\":true"), std::string::npos) << progress;
    EXPECT_NE(progress.find("\"iteration\":" + std::to_string(at)), std::string::npos);
  }
  EXPECT_GT(asked, 0);
  // The resume says where it starts: the stopped evaluation's iteration (0: from the start).
  std::optional<std::int64_t> from;
  TrainHooks resumed;
  resumed.on_start = [&](std::int64_t i) { from = i; };
  ASSERT_TRUE(resume(run, resumed).finished);
  EXPECT_EQ(from, at);
  expect_same_results(tmp.path() / "straight", run);
  EXPECT_TRUE(fs::exists(fs::path(run) / "model.pt"));
}

// 450: a middle evaluation; 900: the last iteration's (the checkpoint is at run.iterations);
// 0: the untrained policy's.
INSTANTIATE_TEST_SUITE_P(Iterations, StopInEvaluation, ::testing::Values(450, 900, 0));

// The real binary: SIGTERM in an evaluation that would last for hours is answered at once.
TEST(ResumeCli, SigtermDuringAnEndlessEvaluationIsAnsweredAtOnce) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string run = (tmp.path() / "run").string();
  const pid_t p = spawn("--preset quick --set run.eval_steps=1000000000000 --out " + run,
                        (tmp.path() / "log").string());
  // Wait until it is in the untrained policy's evaluation (config.toml and the log headers).
  wait_for(fs::path(run) / "metrics.csv");
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const auto sent = std::chrono::steady_clock::now();
  kill(p, SIGTERM);
  int st = 0;
  waitpid(p, &st, 0);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - sent).count();
  EXPECT_LT(seconds, 5.0);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 128 + SIGTERM) << read(tmp.path() / "log");
  EXPECT_NE(read(tmp.path() / "log").find("stopped during the untrained policy's evaluation"),
            std::string::npos)
      << read(tmp.path() / "log");

  // Resumed, it has no checkpoint and says it starts from the beginning (and is stopped again).
  const fs::path again = tmp.path() / "again.log";
  const pid_t q = spawn("--resume " + run, again.string());
  const auto until = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  while (read(again).find('\n') == std::string::npos && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  kill(q, SIGTERM);
  waitpid(q, &st, 0);
  EXPECT_EQ(first_line(read(again)),
            "cdacn train: resuming C-DACN-G on pendulum (state), no checkpoint: from the start, "
            "15000 iterations, output " +
                run);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 128 + SIGTERM) << read(again);
}

// ---- One writer per run (core/run_lock.hpp) ----
TEST(RunLock, ASecondTrainOnAHeldDirectoryIsRefusedBeforeItLooks) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
  const std::string run = root + "/run";
  fs::create_directories(run);
  {
    const RunLock held(run);  // as a concurrent `train --out` that has not written yet
    const std::string msg = cdacn::testing::error_of([&] { train(small(), run); });
    EXPECT_NE(msg.find("in use by another cdacn process (pid " + std::to_string(getpid())),
              std::string::npos)
        << msg;
    EXPECT_FALSE(fs::exists(fs::path(run) / "config.toml"));
  }
  ASSERT_FALSE(train(small(), run, stop_at(300)).finished);
  {
    const RunLock held(run);
    EXPECT_NE(cdacn::testing::error_of([&] { resume(run); }).find("in use"), std::string::npos);
  }
  ASSERT_TRUE(resume(run).finished);
}

// A refused `train --out DIR` leaves DIR as it was: no .lock is made in a folder it refuses,
// and another tool's .lock is never overwritten; a lone .lock of cdacn's (a fresh run that
// died before writing anything) is taken over.
TEST(RunLock, ARefusedOutputDirectoryIsLeftAsItWas) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const fs::path busy = tmp.path() / "busy";
  fs::create_directories(busy);
  std::ofstream(busy / "notes.txt") << "mine";
  EXPECT_NE(cdacn::testing::error_of([&] { train(small(), busy.string()); }).find("not empty"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(busy / RunLock::kFileName));
  std::ofstream(busy / RunLock::kFileName) << "another tool\n";
  EXPECT_NE(cdacn::testing::error_of([&] { train(small(), busy.string()); }).find("refusing"),
            std::string::npos);
  EXPECT_EQ(read(busy / RunLock::kFileName), "another tool\n");
  const fs::path foreign = tmp.path() / "foreign";
  fs::create_directories(foreign);
  std::ofstream(foreign / RunLock::kFileName) << "locked by make\n";
  EXPECT_NE(cdacn::testing::error_of([&] {
              train(small(), foreign.string());
            }).find("holds a .lock that is not cdacn's"),
            std::string::npos);
  EXPECT_EQ(read(foreign / RunLock::kFileName), "locked by make\n");
  const fs::path crashed = tmp.path() / "crashed";
  fs::create_directories(crashed);
  std::ofstream(crashed / RunLock::kFileName) << "12345\n";
  EXPECT_FALSE(train(small(), crashed.string(), stop_at(150)).finished);
  EXPECT_EQ(read(crashed / RunLock::kFileName), std::to_string(getpid()) + "\n");
}

// The real binary: a resume while another resume of the same run is paused mid-run is refused
// with the holder's pid, and the run's logs hold each row once.
TEST(ResumeCli, TwoResumesOfOneRunAtOnce) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
  ASSERT_EQ(run_cli("train " + quick_args(root + "/straight")), 0);
  const std::string run = root + "/run";
  const std::string marker1 = root + "/first.paused";
  const pid_t first =
      spawn(quick_args(run), root + "/first.log", "CDACN_PAUSE_AT=700:" + marker1 + " ");
  wait_for(marker1);
  kill(first, SIGTERM);
  int st = 0;
  waitpid(first, &st, 0);
  ASSERT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 128 + SIGTERM) << read(root + "/first.log");

  const std::string marker2 = root + "/a.paused";
  const pid_t a = spawn("--resume " + run, root + "/a.log", "CDACN_PAUSE_AT=1500:" + marker2 + " ");
  wait_for(marker2);
  const std::string b_log = root + "/b.log";
  const int rc = std::system(
      (std::string(CDACN_BINARY) + " train --resume " + run + " >" + b_log + " 2>&1").c_str());
  EXPECT_EQ(WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, 2);
  const std::string b = read(b_log);
  EXPECT_NE(b.find("cdacn: error: run directory '" + run +
                   "' is in use by another cdacn process (pid " + std::to_string(a) + ")"),
            std::string::npos)
      << b;
  EXPECT_EQ(std::count(b.begin(), b.end(), '\n'), 1) << b;
  // A fresh run into the same directory is refused the same way, before anything is printed.
  EXPECT_EQ(run_cli("train " + quick_args(run)), 2);
  // Deleting RUN/.lock lets no second writer in: the lock is on the directory itself.
  fs::remove(fs::path(run) / RunLock::kFileName);
  const int rc2 = std::system(
      (std::string(CDACN_BINARY) + " train --resume " + run + " >" + b_log + " 2>&1").c_str());
  EXPECT_EQ(WIFEXITED(rc2) ? WEXITSTATUS(rc2) : -1, 2);
  EXPECT_NE(read(b_log).find("is in use by another cdacn process"), std::string::npos)
      << read(b_log);
  kill(a, SIGTERM);
  waitpid(a, &st, 0);
  EXPECT_EQ(run_cli("train --resume " + run), 0);
  expect_same_results(root + "/straight", run);
}

// SIGTERM on a full disk: the checkpoint cannot be written, which is said in one line with
// exit 2 (not "checkpoint written"); the previous one is intact and resumes exactly.
TEST(ResumeCli, StoppedOnAFullDisk) {
  cdacn::testing::SmallDisk disk(64 << 20);
  if (!disk.mounted()) GTEST_SKIP() << disk.skip_reason();
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
  ASSERT_EQ(run_cli("train " + quick_args(root + "/straight")), 0);
  const std::string run = disk.file("run");
  const std::string marker = root + "/paused";
  const pid_t p = spawn(quick_args(run), root + "/log", "CDACN_PAUSE_AT=1234:" + marker + " ");
  wait_for(marker);
  disk.fill();
  kill(p, SIGTERM);
  int st = 0;
  waitpid(p, &st, 0);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 2);
  const std::string log = read(root + "/log");
  EXPECT_EQ(log.find("checkpoint written"), std::string::npos) << log;
  EXPECT_NE(log.find("cdacn: error: no checkpoint at iteration 1234"), std::string::npos) << log;
  EXPECT_NE(log.find("No space left on device"), std::string::npos) << log;
  EXPECT_EQ(
      nlohmann::json::parse(read(fs::path(run) / "checkpoint" / "progress.json"))["iteration"],
      1200);
  disk.free_up();
  EXPECT_EQ(run_cli("train --resume " + run), 0);
  expect_same_results(root + "/straight", run);
}

// A model.pt that is not the one written is never loaded by eval (or video, which loads the
// same way): one line, exit 2.
TEST(ResumeCli, EvalRefusesAFlippedModel) {
  const cdacn::testing::TempDir tmp("cdacn-ckpt");
  const std::string root = tmp.path().string();
  ASSERT_TRUE(train(small(), root + "/run").finished);
  const fs::path model = fs::path(root) / "run" / "model.pt";
  ASSERT_TRUE(fs::exists(checksum_sidecar(model)));
  EXPECT_EQ(run_cli("eval --run " + root + "/run --steps 10"), 0);
  std::string bytes = read(model);
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 1);
  std::ofstream(model, std::ios::binary) << bytes;
  const std::string log = root + "/eval.log";
  const int rc = std::system(
      (std::string(CDACN_BINARY) + " eval --run " + root + "/run >" + log + " 2>&1").c_str());
  EXPECT_EQ(WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, 2);
  const std::string said = read(log);
  EXPECT_NE(said.find("does not match its checksum"), std::string::npos) << said;
  EXPECT_EQ(std::count(said.begin(), said.end(), '\n'), 1) << said;
  EXPECT_NE(cdacn::testing::error_of([&] { load_run(root + "/run"); }).find("checksum"),
            std::string::npos);
  fs::remove(checksum_sidecar(model));
  EXPECT_NE(cdacn::testing::error_of([&] { load_run(root + "/run"); }).find("has no checksum file"),
            std::string::npos);
}

}  // namespace
}  // namespace cdacn::train
