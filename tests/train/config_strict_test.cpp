// What the training configuration refuses, in-process: TOML values of the wrong type (for
// [run], [agent] and [env] keys), recorded run configurations that are empty or incomplete,
// config paths that are not regular files, settings that validate key by key but would stop a
// run (unstable OU noise, a warm-up replay cannot hold), the thread count capped at the cores,
// and the one-line message main() prints for LibTorch errors and allocation failures.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <new>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <c10/util/Exception.h>
#include <c10/util/Logging.h>

#include "cli/failure.hpp"
#include "core/error.hpp"
#include "env/registry.hpp"
#include "test_util.hpp"
#include "train/config_file.hpp"
#include "train/presets.hpp"
#include "train/train_config.hpp"

namespace fs = std::filesystem;
using cdacn::Error;
using cdacn::testing::error_of;
using cdacn::testing::TempDir;
using namespace cdacn::train;

namespace {

// The error of loading `text` as a user config over the quick preset ("" if accepted).
std::string toml_error(const TempDir& dir, const std::string& text) {
  const std::string path = dir.write("c.toml", text);
  TrainConfig c = preset("quick");
  return error_of([&] { load_toml(c, path); });
}

void expect_parts(const std::string& message, const std::vector<std::string>& parts,
                  const std::string& context) {
  EXPECT_FALSE(message.empty()) << context << ": accepted";
  for (const auto& part : parts)
    EXPECT_NE(message.find(part), std::string::npos)
        << context << ": wanted '" << part << "' in: " << message;
}

}  // namespace

TEST(TomlTypes, EveryKeyNeedsAValueOfItsType) {
  TempDir dir("cdacn-strict");
  struct Case {
    std::string text;
    std::vector<std::string> says;
  };
  const std::string file = "config " + dir.file("c.toml");
  const std::vector<Case> cases = {
      {"[run]\niterations = \"3000\"\n",
       {file + " line 2 (run.iterations): \"3000\" is a string, not an integer"}},
      {"\n[run]\niterations = 3000.0\n",
       {file + " line 3 (run.iterations): 3000.0 is a float, not an integer"}},
      {"[agent]\nconsolidated = 1\n",
       {"line 2 (agent.consolidated): 1 is an integer, not a boolean (true or false)"}},
      {"[agent]\nconsolidated = \"true\"\n",
       {"(agent.consolidated): \"true\" is a string, not a boolean", "drop the quotes"}},
      {"[agent]\ngamma = \"0.9\"\n", {"(agent.gamma): \"0.9\" is a string, not a number"}},
      {"[agent]\nrule = 1\n", {"(agent.rule): 1 is an integer, not a string (one of S|TD|G|H)"}},
      {"[agent]\nexploration = true\n", {"(agent.exploration): true is a boolean, not a string"}},
      {"[run]\nenv = 2.5\n", {"(run.env): 2.5 is a float, not a string"}},
      {"[run]\ndemonstrations = 3\n", {"(run.demonstrations): 3 is an integer, not a string"}},
      {"[run]\nseed = 2020-01-01\n",
       {"(run.seed): expected a number, string or boolean, got a date"}},
      // [env] settings are typed by the environment [run] chose (the quick preset: pendulum).
      {"[env]\nmax_episode_steps = 100.0\n",
       {"line 2 (env.max_episode_steps): 100.0 is a float, not an integer"}},
      {"[env]\ndt = \"0.05\"\n", {"(env.dt): \"0.05\" is a string, not a number"}},
      {"[run]\nenv = \"acrobot\"\n[env]\ndynamics = 1\n",
       {"line 4 (env.dynamics): 1 is an integer, not a string"}},
      {"[run]\nenv = \"bounce\"\n[env]\nblock_rows = 4.0\n",
       {"(env.block_rows): 4.0 is a float, not an integer"}},
  };
  for (const auto& c : cases) expect_parts(toml_error(dir, c.text), c.says, c.text);

  // The right types: an integer is a fine real, and each value lands where it should.
  const std::string ok =
      dir.write("ok.toml",
                "[run]\nenv = \"acrobot\"\niterations = 3000\n[agent]\ngamma = 1\nactor_lr = 1e-4\n"
                "consolidated = false\nrule = \"TD\"\n[env]\ndt = 1\nmax_episode_steps = 100\n"
                "dynamics = \"nips\"\n");
  TrainConfig c = preset("quick");
  load_toml(c, ok);
  EXPECT_EQ(c.run.iterations, 3000);
  EXPECT_EQ(c.learner.gamma, 1.0);
  EXPECT_EQ(c.learner.actor_lr, 1e-4);
  EXPECT_FALSE(c.net.consolidated);
  EXPECT_EQ(c.learner.rule, cdacn::agent::ActorRule::TemporalDifference);
  c.validate();
  const std::string toml = c.to_toml();
  EXPECT_NE(toml.find("\ndt = 1.0\n"), std::string::npos) << toml;
  EXPECT_NE(toml.find("\nmax_episode_steps = 100\n"), std::string::npos) << toml;
  EXPECT_NE(toml.find("\ndynamics = \"nips\"\n"), std::string::npos) << toml;

  // --set stays text: "3000" and "1" are what a command line gives.
  TrainConfig s = preset("quick");
  s.set("run.iterations", "3000");
  s.set("agent.consolidated", "1");
  EXPECT_EQ(s.run.iterations, 3000);
  EXPECT_TRUE(s.net.consolidated);
}

TEST(RecordedConfig, AnEmptyOrIncompleteRunConfigurationIsRefused) {
  TempDir dir("cdacn-strict");
  TrainConfig full = preset("quick");
  const std::string text = full.to_toml();
  EXPECT_EQ(load_recorded_config_text(text, "rec").to_toml(), text);  // complete: accepted

  EXPECT_EQ(error_of([&] { load_recorded_config(dir.write("config.toml", "")); }),
            "config " + dir.file("config.toml") + " is empty (not a recorded run configuration)");
  EXPECT_EQ(error_of([&] { load_recorded_config_text("# only a comment\n\n", "p.json"); }),
            "config p.json is empty (not a recorded run configuration)");
  // The first missing key in the order config.toml lists them.
  expect_parts(error_of([&] { load_recorded_config_text("[run]\nenv = \"pendulum\"\n", "rec"); }),
               {"config rec: run.observation is missing", "incomplete"}, "[run] env only");
  const auto without = [&](const std::string& line) {  // `text` without this whole line
    std::string t = text;
    const auto at = t.find("\n" + line);
    EXPECT_NE(at, std::string::npos) << line;
    return at == std::string::npos ? t : t.erase(at + 1, line.size());
  };
  expect_parts(error_of([&] { load_recorded_config_text(without("gamma = 0.98\n"), "rec"); }),
               {"config rec: agent.gamma is missing"}, "no gamma");
  // The environment's settings are recorded too (every one of them).
  expect_parts(error_of([&] { load_recorded_config_text(without("g = 10.0\n"), "rec"); }),
               {"config rec: env.g is missing"}, "no env.g");
  std::string no_env = text.substr(0, text.find("\n[env]"));
  expect_parts(error_of([&] { load_recorded_config_text(no_env, "rec"); }), {"is missing", "env."},
               "no [env]");
  // Wrong types are refused in recorded configs as well.
  std::string wrong = text;
  wrong.replace(wrong.find("iterations = 15000"), 18, "iterations = \"15000\"");
  expect_parts(error_of([&] { load_recorded_config_text(wrong, "rec"); }),
               {"(run.iterations): \"15000\" is a string, not an integer"}, "string iterations");

  // A config written before a key existed lacks it, and reads as what ran then.
  const TrainConfig old =
      load_recorded_config_text(without("torso_update = \"two-adam\"\n"), "rec");
  EXPECT_EQ(old.learner.torso_update, cdacn::agent::TorsoUpdate::Summed);
  std::string oldest = text;
  for (const auto& [key, value] : legacy_values()) {
    const std::string name = key.substr(key.find('.') + 1) + " = ";
    const auto at = oldest.find("\n" + name);
    ASSERT_NE(at, std::string::npos) << key;
    oldest.erase(at + 1, oldest.find('\n', at + 1) - at);
  }
  const TrainConfig first = load_recorded_config_text(oldest, "rec");
  EXPECT_EQ(first.learner.torso_update, cdacn::agent::TorsoUpdate::Summed);
  EXPECT_EQ(first.exploration.kind, cdacn::agent::Exploration::Epsilon);
  EXPECT_EQ(first.learner.tau, 0.0);
  EXPECT_EQ(first.learner.implementation, cdacn::agent::Implementation::LibTorch);

  // Every legacy value but torso_update's and learner's is today's default: reading an older
  // config as the default changes nothing for the runs that still resume. (Those two were
  // something else then: one Adam on the sum, and LibTorch's update, which the fused learner
  // matches only to rounding.)
  TrainConfig defaults;
  const cdacn::ParamSet ps = defaults.params();
  for (const auto& [key, value] : legacy_values()) {
    if (key == "agent.torso_update" || key == "run.learner") continue;
    TrainConfig probe;
    probe.set(key, value);
    EXPECT_EQ(probe.params().get(key), ps.get(key)) << key;
  }

  // A user --config may be partial (it layers over a preset), and empty.
  TrainConfig user = preset("quick");
  load_toml(user, dir.write("partial.toml", "[agent]\ngamma = 0.9\n"));
  EXPECT_EQ(user.learner.gamma, 0.9);
  load_toml(user, dir.write("empty.toml", ""));
  EXPECT_EQ(user.learner.gamma, 0.9);
}

// An environment setting added after configs were recorded (bounce's state_blocks) reads as its
// legacy value when a recorded config lacks it; every other setting is still required, and the
// value a config records wins.
TEST(RecordedConfig, AnEnvironmentSettingAddedLaterReadsAsItsLegacyValue) {
  const auto env_value = [](const TrainConfig& t, const std::string& key) {
    std::string v = "(unset)";
    for (const auto& [k, value] : t.env_settings)
      if (k == key) v = value;
    return v;
  };
  TrainConfig c = preset("bounce-state");
  c.set("env.state_blocks", "none");
  const std::string text = c.to_toml();
  const std::string line = "state_blocks = \"none\"\n";
  const auto at = text.find(line);
  ASSERT_NE(at, std::string::npos) << text;
  EXPECT_EQ(env_value(load_recorded_config_text(text, "rec"), "state_blocks"), "none");
  std::string old = text;
  old.erase(at, line.size());
  const TrainConfig read = load_recorded_config_text(old, "rec");
  EXPECT_EQ(env_value(read, "state_blocks"), "codes");
  EXPECT_EQ(cdacn::env::env_info("bounce").legacy_settings(),
            (cdacn::Overrides{{"state_blocks", "codes"}}));
  EXPECT_TRUE(cdacn::env::env_info("acrobot").legacy_settings().empty());
  std::string no_width = old;
  no_width.erase(
      no_width.find("\nwidth = ") + 1,
      no_width.find('\n', no_width.find("\nwidth = ") + 1) - no_width.find("\nwidth = "));
  expect_parts(error_of([&] { load_recorded_config_text(no_width, "rec"); }),
               {"config rec: env.width is missing"}, "no env.width");
}

// The legacy values as they were listed by hand before each key's declaration carried its own
// (src/train/train_config.cpp at b7ce0ad): deriving them from the key table must give exactly
// these pairs (order aside: each sets its own key), and no key twice. A key added later with a
// legacy value adds its pair here: a recorded config may lack exactly these keys.
TEST(RecordedConfig, LegacyValuesAreTheOnesListedBeforeTheKeyTableCarriedThem) {
  const std::map<std::string, std::string> listed{{"run.checkpoint_every", "10000"},
                                                  {"run.channels_last", "true"},
                                                  {"run.precision", "fp32"},
                                                  {"agent.torso_update", "summed"},
                                                  {"run.learner", "libtorch"},
                                                  {"agent.features", "256"},
                                                  {"agent.head_hidden", "128"},
                                                  {"agent.exploration", "epsilon"},
                                                  {"agent.noise_sigma", "0.1"},
                                                  {"agent.ou_theta", "0.15"},
                                                  {"agent.ou_dt", "1"},
                                                  {"agent.random_steps", "0"},
                                                  {"agent.tau", "0"},
                                                  {"agent.twin_critics", "false"},
                                                  {"agent.policy_delay", "1"},
                                                  {"agent.target_noise", "0"},
                                                  {"agent.target_noise_clip", "0.5"},
                                                  {"agent.critic_weight_decay", "0"},
                                                  {"agent.demo_fraction", "0"},
                                                  {"agent.action_l2", "0"}};
  const cdacn::Overrides& derived = legacy_values();
  const std::map<std::string, std::string> as_map(derived.begin(), derived.end());
  EXPECT_EQ(as_map, listed);
  EXPECT_EQ(derived.size(), listed.size());
}

TEST(ConfigPath, MustBeAReadableRegularFile) {
  TempDir dir("cdacn-strict");
  fs::create_directories(dir.file("adir"));
  TrainConfig c = preset("quick");
  EXPECT_EQ(error_of([&] { load_toml(c, dir.file("adir")); }),
            "config file '" + dir.file("adir") + "' is a directory, not a TOML file");
  EXPECT_EQ(error_of([&] { load_recorded_config(dir.file("adir")); }),
            "config file '" + dir.file("adir") + "' is a directory, not a TOML file");
  EXPECT_EQ(error_of([&] { load_toml(c, dir.file("missing.toml")); }),
            "config file '" + dir.file("missing.toml") + "' does not exist");
  EXPECT_EQ(error_of([&] { load_toml(c, "/dev/null"); }),
            "config file '/dev/null' is not a regular file");
  if (HasFailure()) return;  // a reader that opens FIFOs would block below
  // A FIFO would block a reader forever: refused without opening it.
  const std::string fifo = dir.file("fifo.toml");
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_EQ(error_of([&] { load_toml(c, fifo); }),
            "config file '" + fifo + "' is not a regular file");
}

TEST(Validation, UnstableOuNoiseIsRefusedBeforeTheRun) {
  TrainConfig c = preset("pendulum-state");
  c.set("agent.exploration", "ou");
  c.set("agent.noise_sigma", "10");
  c.set("agent.ou_theta", "10");
  c.set("agent.ou_dt", "10");
  expect_parts(error_of([&] { c.validate(); }),
               {"agent.ou_theta * agent.ou_dt must be <= 2", "10 * 10 = 100"}, "theta dt 100");
  c.set("agent.ou_theta", "0.25");
  c.set("agent.ou_dt", "8.5");
  EXPECT_NE(error_of([&] { c.validate(); }), "") << "theta dt 2.125";
  c.set("agent.ou_dt", "8");  // theta dt = 2: x alternates sign, a random walk in size
  EXPECT_EQ(error_of([&] { c.validate(); }), "");
  c.set("agent.ou_theta", "0");  // no mean reversion: a random walk, allowed
  c.set("agent.ou_dt", "10");
  EXPECT_EQ(error_of([&] { c.validate(); }), "");
  // Without OU exploration the OU keys do nothing, so they are not checked.
  TrainConfig e = preset("pendulum-state");
  e.set("agent.ou_theta", "10");
  e.set("agent.ou_dt", "10");
  EXPECT_EQ(error_of([&] { e.validate(); }), "");
}

TEST(Validation, AWarmUpLargerThanReplayIsRefused) {
  TrainConfig c = preset("quick");
  c.set("agent.replay_capacity", "999");  // the warm-up is 1000
  expect_parts(error_of([&] { c.validate(); }),
               {"agent.warmup (1000) must be <= agent.replay_capacity (999)"}, "warmup");
  c.set("agent.replay_capacity", "1000");
  EXPECT_EQ(error_of([&] { c.validate(); }), "");
}

TEST(Threads, MoreThanTheCoresAreCappedAndTheConfigKeepsWhatWasAsked) {
  const unsigned cores = std::thread::hardware_concurrency();
  TrainConfig c = preset("quick");
  c.set("run.threads", "256");
  const int expected = cores == 0 ? 256 : static_cast<int>(std::min(256u, cores));
  EXPECT_EQ(c.threads_used(), expected);
  EXPECT_EQ(c.resolved_threads(), 256);  // what the config asks
  EXPECT_NE(c.to_toml().find("\nthreads = 256\n"), std::string::npos);
  c.set("run.threads", "1");
  EXPECT_EQ(c.threads_used(), 1);
  c.set("run.threads", "0");  // auto
  EXPECT_EQ(c.threads_used(), 1);
  c.set("run.observation", "pixels");
  EXPECT_EQ(c.threads_used(), cores == 1 ? 1 : 2);
}

TEST(FailureMessage, LibTorchErrorsLoseTheirBacktraceAndAllocationFailuresSayOutOfMemory) {
  try {
    TORCH_CHECK(false, "mat1 and mat2 shapes cannot be multiplied (1x6 and 3x256)");
    FAIL() << "no throw";
  } catch (const c10::Error& e) {
    ASSERT_NE(std::string(e.what()).find('\n'), std::string::npos) << "what() has a backtrace";
    EXPECT_EQ(cdacn::cli::failure_message(e),
              "LibTorch: mat1 and mat2 shapes cannot be multiplied (1x6 and 3x256)");
  }
  const std::string oom = cdacn::cli::failure_message(std::bad_alloc());
  EXPECT_EQ(oom.rfind("out of memory (std::bad_alloc)", 0), 0u) << oom;
  EXPECT_EQ(oom.find('\n'), std::string::npos);
  try {
    // As LibTorch's CPU allocator reports it: "[enforce fail at alloc_cpu.cpp:75] err == 0. ..."
    const int err = 12;
    CAFFE_ENFORCE(err == 0,
                  "DefaultCPUAllocator: can't allocate memory: you tried to allocate 8 bytes.");
    FAIL() << "no throw";
  } catch (const c10::Error& e) {
    const std::string m = cdacn::cli::failure_message(e);
    EXPECT_EQ(m.rfind("out of memory (DefaultCPUAllocator: can't allocate memory", 0), 0u) << m;
    EXPECT_EQ(m.find("enforce fail"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
  EXPECT_EQ(cdacn::cli::failure_message(std::runtime_error("two\nlines")),
            "unexpected failure: two");
}
