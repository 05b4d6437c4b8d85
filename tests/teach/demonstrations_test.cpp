// Demonstrations files (src/teach/demonstrations.hpp) and the teacher recorder
// (src/teach/teacher.hpp): bit-exact round trips, replays that reproduce the recorded return
// in the deterministic environments, every malformed-file case (each an Error naming the file
// and line), and refusing demonstrations from another environment or other settings.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "env/bounce/bounce.hpp"
#include "env/frame_stack.hpp"
#include "env/registry.hpp"
#include "teach/demonstrations.hpp"
#include "teach/teacher.hpp"
#include "test_util.hpp"

namespace cdacn::teach {
namespace {

namespace fs = std::filesystem;
using cdacn::testing::error_of;

using cdacn::testing::TempDir;  // removed however the test ends

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

Demonstrations bounce_demos(std::vector<DemoEpisode> episodes) {
  const auto env = env::make_env("bounce");
  Demonstrations d = demonstrations_for(*env, "scripted");
  d.episodes = std::move(episodes);
  return d;
}

TEST(Demonstrations, RoundTripIsBitExact) {
  TempDir dir;
  const double awkward[] = {0.1,
                            -0.0,
                            0.0,
                            1.0 / 3.0,
                            -1.0,
                            1.0,
                            std::nextafter(1.0, 0.0),
                            -std::nextafter(1.0, 0.0),
                            std::numeric_limits<double>::denorm_min(),
                            -1e-300,
                            0.7071067811865476,
                            2.5e-3};
  DemoEpisode a;
  a.seed = std::numeric_limits<std::uint64_t>::max();
  for (double v : awkward) a.actions.push_back({v});
  a.total_reward = -0.1 - 0.2;  // -0.30000000000000004
  DemoEpisode b;
  b.seed = 7;
  b.actions = {{0.0}, {1.0}};
  b.total_reward = 1e300;
  const Demonstrations d = bounce_demos({a, b});
  const std::string path = dir.file("d.jsonl");
  write_demonstrations(d, path, false);

  const Demonstrations r = read_demonstrations(path);
  EXPECT_EQ(r.env, "bounce");
  EXPECT_EQ(r.teacher, "scripted");
  EXPECT_EQ(r.env_config, d.env_config);
  ASSERT_EQ(r.episodes.size(), 2u);
  for (std::size_t e = 0; e < 2; ++e) {
    EXPECT_EQ(r.episodes[e].seed, d.episodes[e].seed);
    EXPECT_TRUE(same_bits(r.episodes[e].total_reward, d.episodes[e].total_reward));
    ASSERT_EQ(r.episodes[e].actions.size(), d.episodes[e].actions.size());
    for (std::size_t t = 0; t < d.episodes[e].actions.size(); ++t)
      EXPECT_TRUE(same_bits(r.episodes[e].actions[t][0], d.episodes[e].actions[t][0]))
          << "episode " << e << " step " << t << ": wrote " << d.episodes[e].actions[t][0]
          << " read " << r.episodes[e].actions[t][0];
  }
  EXPECT_TRUE(std::signbit(r.episodes[0].actions[1][0]));  // -0.0 kept its sign

  // The layout of the file: the header first (keys in the documented order), one line per
  // episode, shortest round-trip reals, nothing left behind but the file.
  const std::string text = slurp(path);
  EXPECT_EQ(text.rfind("{\"format\":\"cdacn-demonstrations\",\"version\":1,\"env\":\"bounce\","
                       "\"env_config\":{",
                       0),
            0u)
      << text.substr(0, 200);
  EXPECT_NE(text.find("\"teacher\":\"scripted\"}\n"), std::string::npos);
  EXPECT_NE(text.find("\n{\"seed\":18446744073709551615,\"actions\":[[0.1],[-0.0],[0.0],"),
            std::string::npos);
  EXPECT_NE(text.find("\"total_reward\":-0.30000000000000004}\n"), std::string::npos);
  EXPECT_NE(text.find("\n{\"seed\":7,\"actions\":[[0.0],[1.0]],\"total_reward\":1e+300}\n"),
            std::string::npos);
  EXPECT_EQ(dir.names(), std::vector<std::string>{"d.jsonl"});
}

TEST(Demonstrations, RefusesToOverwriteWithoutForce) {
  TempDir dir;
  const std::string path = dir.write("d.jsonl", "keep me");
  DemoEpisode ep{1, {{0.5}}, 0.0};
  const std::string msg = error_of([&] { write_demonstrations(bounce_demos({ep}), path, false); });
  EXPECT_NE(msg.find("already exists (use --force to overwrite it)"), std::string::npos) << msg;
  EXPECT_EQ(slurp(path), "keep me");
  write_demonstrations(bounce_demos({ep}), path, true);
  EXPECT_EQ(read_demonstrations(path).episodes.at(0).seed, 1u);
  EXPECT_EQ(dir.names(), std::vector<std::string>{"d.jsonl"});  // no .tmp left
}

TEST(Demonstrations, InvalidDemonstrationsAreNotWritten) {
  TempDir dir;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    std::vector<DemoEpisode> episodes;
    std::string teacher, expected;
  };
  const std::vector<Case> cases = {
      {{}, "scripted", "no episodes"},
      {{{0, {}, 0.0}}, "scripted", "episode 1: no actions"},
      {{{0, {{0.5}, {nan}}, 0.0}}, "scripted", "episode 1: step 2: action value 1 is not finite"},
      {{{0, {{inf}}, 0.0}}, "scripted", "not finite"},
      {{{0, {{0.5}}, 0.0}, {0, {{1.5}}, 0.0}},
       "scripted",
       "episode 2: step 1: action value 1 = 1.5 is outside [-1, 1]"},
      {{{0, {{0.5}, {0.5, 0.5}}, 0.0}},
       "scripted",
       "action has 2 value(s), the first action has 1"},
      {{{0, {{0.5}}, nan}}, "scripted", "total_reward is not finite"},
      {{{0, {{0.5}}, 0.0}}, "robot", "unknown teacher 'robot' (known: scripted, human)"},
  };
  for (const auto& c : cases) {
    Demonstrations d = bounce_demos(c.episodes);
    d.teacher = c.teacher;
    const std::string msg = error_of([&] { write_demonstrations(d, dir.file("x.jsonl"), false); });
    EXPECT_NE(msg.find(c.expected), std::string::npos)
        << "expected '" << c.expected << "', got '" << msg << "'";
    EXPECT_TRUE(dir.names().empty()) << c.expected;
  }
}

// A valid file with one bounce episode, to break line by line.
std::string valid_header() {
  const auto env = env::make_env("bounce");
  return "{\"format\":\"cdacn-demonstrations\",\"version\":1,\"env\":\"bounce\",\"env_config\":" +
         env->spec().config.dump() + ",\"teacher\":\"human\"}\n";
}
const std::string kEpisode = "{\"seed\":3,\"actions\":[[1.0],[-1],[0.25]],\"total_reward\":0.0}\n";

TEST(Demonstrations, ReadsValidFilesWithBlankLinesAndWindowsLineEnds) {
  TempDir dir;
  std::string crlf = valid_header() + "\n" + kEpisode + "   \n" + kEpisode;
  for (std::size_t i = 0; (i = crlf.find('\n', i)) != std::string::npos; i += 2)
    crlf.replace(i, 1, "\r\n");
  const Demonstrations d = read_demonstrations(dir.write("ok.jsonl", crlf));
  EXPECT_EQ(d.teacher, "human");
  ASSERT_EQ(d.episodes.size(), 2u);
  EXPECT_EQ(d.episodes[1].seed, 3u);
  EXPECT_EQ(d.episodes[1].actions, (std::vector<std::vector<double>>{{1.0}, {-1.0}, {0.25}}));
  EXPECT_EQ(total_steps(d), 6);
}

// A FIFO, socket or device as the demonstrations file would block or never end: refused unread.
TEST(Demonstrations, ANonRegularFileIsRefusedUnread) {
  TempDir dir;
  ASSERT_EQ(::mkfifo(dir.file("fifo").c_str(), 0644), 0);
  EXPECT_NE(error_of([&] { read_demonstrations(dir.file("fifo")); })
                .find("demonstrations file '" + dir.file("fifo") +
                      "' is not a regular file (a FIFO, which would block its reader)"),
            std::string::npos);
  EXPECT_NE(error_of([&] {
              read_demonstrations("/dev/zero");
            }).find("'/dev/zero' is not a regular file (a device)"),
            std::string::npos);
}

TEST(Demonstrations, EveryMalformedFileIsAnErrorNamingFileAndLine) {
  TempDir dir;
  const std::string h = valid_header();
  auto ep = [](const std::string& body) { return body + "\n"; };
  struct Case {
    std::string text, expected;
  };
  const std::vector<Case> cases = {
      {"", "is empty"},
      {"\n  \n", "is empty"},
      {h, "has no episodes"},
      {"not json\n" + kEpisode, "line 1: not valid JSON"},
      {"[1,2]\n", "line 1: the header is not a JSON object"},
      {"{\"format\":\"something-else\",\"version\":1}\n", "line 1: not a demonstrations file"},
      {"{\"version\":1,\"env\":\"bounce\"}\n", "line 1: not a demonstrations file"},
      {"{\"format\":\"cdacn-demonstrations\",\"version\":2,\"env\":\"bounce\",\"env_config\":{},"
       "\"teacher\":\"human\"}\n",
       "line 1: unsupported version 2 (this build reads version 1)"},
      {"{\"format\":\"cdacn-demonstrations\",\"version\":\"1\",\"env\":\"bounce\",\"env_config\":{}"
       ","
       "\"teacher\":\"human\"}\n",
       "line 1: unsupported version \"1\""},
      {"{\"format\":\"cdacn-demonstrations\",\"version\":1,\"env_config\":{},\"teacher\":\"human\"}"
       "\n",
       "line 1: missing key 'env'"},
      {"{\"format\":\"cdacn-demonstrations\",\"version\":1,\"env\":\"bounce\",\"teacher\":"
       "\"human\"}\n",
       "line 1: missing key 'env_config'"},
      {"{\"format\":\"cdacn-demonstrations\",\"version\":1,\"env\":\"bounce\",\"env_config\":{}}\n",
       "line 1: missing key 'teacher'"},
      {"{\"format\":\"cdacn-demonstrations\",\"version\":1,\"env\":\"bounce\",\"env_config\":{},"
       "\"teacher\":\"human\",\"extra\":1}\n",
       "line 1: unknown key 'extra'"},
      {"{\"format\":\"cdacn-demonstrations\",\"version\":1,\"env\":\"\",\"env_config\":{},"
       "\"teacher\":\"human\"}\n",
       "line 1: \"env\" must be a non-empty string"},
      {"{\"format\":\"cdacn-demonstrations\",\"version\":1,\"env\":\"bounce\",\"env_config\":[],"
       "\"teacher\":\"human\"}\n",
       "line 1: \"env_config\" must be an object"},
      {"{\"format\":\"cdacn-demonstrations\",\"version\":1,\"env\":\"bounce\",\"env_config\":{},"
       "\"teacher\":\"robot\"}\n",
       "line 1: \"teacher\" must be one of scripted, human, got \"robot\""},
      {h + "{\"seed\":3,\"actions\":[[1.0]]\n", "line 2: not valid JSON"},
      {h + "\n" + ep("{\"actions\":[[1.0]],\"total_reward\":0}"), "line 3: missing key 'seed'"},
      {h + ep("{\"seed\":3,\"total_reward\":0}"), "line 2: missing key 'actions'"},
      {h + ep("{\"seed\":3,\"actions\":[[1.0]]}"), "line 2: missing key 'total_reward'"},
      {h + ep("{\"seed\":3,\"actions\":[[1.0]],\"total_reward\":0,\"steps\":1}"),
       "line 2: unknown key 'steps'"},
      {h + ep("{\"seed\":-1,\"actions\":[[1.0]],\"total_reward\":0}"),
       "line 2: \"seed\" must be an integer in [0, 2^64), got -1"},
      {h + ep("{\"seed\":1.5,\"actions\":[[1.0]],\"total_reward\":0}"),
       "\"seed\" must be an integer"},
      {h + ep("{\"seed\":\"3\",\"actions\":[[1.0]],\"total_reward\":0}"),
       "\"seed\" must be an integer"},
      {h + ep("{\"seed\":18446744073709551616,\"actions\":[[1.0]],\"total_reward\":0}"),
       "\"seed\" must be an integer"},
      {h + ep("{\"seed\":3,\"actions\":[[1.0]],\"total_reward\":\"x\"}"),
       "line 2: \"total_reward\" is not a number: \"x\""},
      {h + ep("{\"seed\":3,\"actions\":[[1.0]],\"total_reward\":1e999}"),
       "line 2: not valid JSON (number overflow parsing '1e999')"},
      {h + ep("{\"seed\":3,\"actions\":[[NaN]],\"total_reward\":0}"), "line 2: not valid JSON"},
      {h + ep("{\"seed\":3,\"actions\":[[Infinity]],\"total_reward\":0}"),
       "line 2: not valid JSON"},
      {h + ep("{\"seed\":3,\"actions\":[[null]],\"total_reward\":0}"),
       "line 2: step 1 action value 1 is not a number: null"},
      {h + ep("{\"seed\":3,\"actions\":{},\"total_reward\":0}"),
       "line 2: \"actions\" must be an array of actions"},
      {h + ep("{\"seed\":3,\"actions\":[],\"total_reward\":0}"),
       "line 2: the episode has no actions"},
      {h + ep("{\"seed\":3,\"actions\":[0.5],\"total_reward\":0}"),
       "line 2: step 1: an action must be an array of numbers"},
      {h + ep("{\"seed\":3,\"actions\":[[0.5],[]],\"total_reward\":0}"),
       "line 2: step 2: an action has no values"},
      {h + ep("{\"seed\":3,\"actions\":[[0.5],[1.0000000000000002]],\"total_reward\":0}"),
       "line 2: step 2: action value 1 = 1.0000000000000002 is outside [-1, 1]"},
      {h + ep("{\"seed\":3,\"actions\":[[-2]],\"total_reward\":0}"), "= -2 is outside [-1, 1]"},
      {h + kEpisode + ep("{\"seed\":3,\"actions\":[[0.5,0.5]],\"total_reward\":0}"),
       "line 3: step 1: action has 2 value(s), the first action has 1"},
      {h + ep("[1]"), "line 2: an episode must be a JSON object"},
  };
  for (const auto& c : cases) {
    const std::string path = dir.write("bad.jsonl", c.text);
    const std::string msg = error_of([&] { read_demonstrations(path); });
    EXPECT_NE(msg.find(c.expected), std::string::npos)
        << "file:\n"
        << c.text.substr(0, 300) << "\nexpected '" << c.expected << "'\ngot '" << msg << "'";
    EXPECT_NE(msg.find("'" + path + "'"), std::string::npos) << msg;  // names the file
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;              // one line
  }
  EXPECT_NE(error_of([&] {
              read_demonstrations(dir.file("missing.jsonl"));
            }).find("cannot read demonstrations file"),
            std::string::npos);
  EXPECT_NE(error_of([&] { read_demonstrations(dir.file("")); }).find("is a directory"),
            std::string::npos);
}

// ---- Replays in the deterministic environments.

TEST(Demonstrations, ScriptedEpisodesReplayToTheirReturnThroughAFile) {
  TempDir dir;
  for (const std::string name : {"bounce", "acrobot", "pendulum", "acrobot-gymnasium"}) {
    const auto env = env::make_env(name);
    const auto controller = env::env_info(name).make_controller(*env);
    Demonstrations d = demonstrations_for(*env, "scripted");
    std::vector<std::vector<double>> final_states;
    for (std::uint64_t seed : {11u, 12u}) {
      d.episodes.push_back(run_controller_episode(*env, controller, seed, 300));
      final_states.push_back(env->physical_state());
    }
    const std::string path = dir.file(name + ".jsonl");
    write_demonstrations(d, path, false);
    const Demonstrations r = read_demonstrations(path);
    check_compatible(r, env->spec());

    const auto fresh = env::make_env(name);
    for (std::size_t e = 0; e < r.episodes.size(); ++e) {
      std::int64_t steps = 0;
      double sum = 0;
      replay_episode(*fresh, r.episodes[e], [&](const env::StepResult& s) {
        ++steps;
        sum += s.reward;
      });
      EXPECT_EQ(steps, static_cast<std::int64_t>(r.episodes[e].actions.size())) << name;
      EXPECT_TRUE(same_bits(sum, d.episodes[e].total_reward)) << name;
      EXPECT_EQ(fresh->physical_state(), final_states[e]) << name << " episode " << e;
    }
  }
}

TEST(Demonstrations, ReplayThroughAFrameStackRebuildsThePixelObservations) {
  // What a pixel trainer does: replay through its frame stack. The stacked frames after every
  // step equal those of the recording run.
  const auto env = env::make_env("bounce");
  const auto controller = env::env_info("bounce").make_controller(*env);
  env::FrameStack recording(*env, 4);
  recording.reset(21);
  DemoEpisode ep{21, {}, 0.0};
  std::vector<std::vector<std::uint8_t>> frames;
  std::vector<double> a(1);
  for (int t = 0; t < 120; ++t) {
    controller(*env, a);
    ep.total_reward += recording.step(a).reward;
    ep.actions.push_back(a);
    frames.emplace_back(recording.size());
    recording.observe(frames.back());
  }
  const auto fresh = env::make_env("bounce");
  env::FrameStack stack(*fresh, 4);
  std::size_t t = 0;
  std::vector<std::uint8_t> seen(stack.size());
  replay_episode([&](std::uint64_t s) { stack.reset(s); },
                 [&](std::span<const double> x) { return stack.step(x); }, ep,
                 [&](const env::StepResult&) {
                   stack.observe(seen);
                   EXPECT_EQ(seen, frames.at(t)) << "step " << t;
                   ++t;
                 });
  EXPECT_EQ(t, 120u);
}

TEST(Demonstrations, TheScriptedBounceTeacherScores) {
  // The teacher is worth learning from: over 600 steps it breaks green blocks and returns more
  // than a still paddle (which loses the ball about every 70 steps).
  const auto env = env::make_env("bounce");
  const auto controller = env::env_info("bounce").make_controller(*env);
  const DemoEpisode ep = run_controller_episode(*env, controller, 0, 600);
  EXPECT_EQ(ep.actions.size(), 600u);
  EXPECT_GT(ep.total_reward, 1.0);
  for (const auto& a : ep.actions) {
    ASSERT_EQ(a.size(), 1u);
    EXPECT_LE(std::abs(a[0]), 1.0);
  }
}

TEST(Demonstrations, ReplayRefusesAWrongReturnAndAnEpisodeThatEndsEarly) {
  const auto env = env::make_env("bounce");
  const auto controller = env::env_info("bounce").make_controller(*env);
  DemoEpisode ep = run_controller_episode(*env, controller, 5, 200);
  ASSERT_NE(ep.total_reward, 0.0);  // blocks were hit: a wrong return is detectable
  EXPECT_NO_THROW(replay_episode(*env, ep, {}));

  DemoEpisode off = ep;
  off.total_reward += 1e-6;
  std::string msg = error_of([&] { replay_episode(*env, off, {}); });
  EXPECT_NE(msg.find("seed 5 replays to a return of"), std::string::npos) << msg;
  off.total_reward = ep.total_reward * (1 + 1e-12);  // rounding-level: accepted
  EXPECT_NO_THROW(replay_episode(*env, off, {}));

  // Another environment (a 50-step time limit) ends the episode before its last action.
  const auto shorter = env::make_env("bounce", {{"max_episode_steps", "50"}});
  int calls = 0;
  msg = error_of([&] { replay_episode(*shorter, ep, [&](const env::StepResult&) { ++calls; }); });
  EXPECT_NE(msg.find("ended after 50 of its 200 steps"), std::string::npos) << msg;
  EXPECT_EQ(calls, 50);
}

TEST(Demonstrations, CheckCompatibleRefusesOtherEnvsSettingsAndActionSizes) {
  const auto bounce = env::make_env("bounce");
  Demonstrations d = demonstrations_for(*bounce, "scripted");
  d.episodes.push_back({0, {{0.5}}, 0.0});
  EXPECT_NO_THROW(check_compatible(d, bounce->spec()));

  const auto acrobot = env::make_env("acrobot");
  std::string msg = error_of([&] { check_compatible(d, acrobot->spec()); });
  EXPECT_NE(msg.find("recorded in 'bounce', not in 'acrobot'"), std::string::npos) << msg;

  const auto faster = env::make_env("bounce", {{"paddle_speed", "4"}, {"friction", "0.25"}});
  msg = error_of([&] { check_compatible(d, faster->spec()); });
  EXPECT_NE(msg.find("other bounce settings: friction = 0.5 in the file, 0.25 here, "
                     "paddle_speed = 3.0 in the file, 4.0 here"),
            std::string::npos)
      << msg;

  // A setting the file lacks (an older build, say) is a difference too.
  Demonstrations older = d;
  older.env_config.erase("friction");
  msg = error_of([&] { check_compatible(older, bounce->spec()); });
  EXPECT_NE(msg.find("friction = (absent) in the file, 0.5 here"), std::string::npos) << msg;

  env::EnvSpec two_d = bounce->spec();
  two_d.action_dim = 2;
  msg = error_of([&] { check_compatible(d, two_d); });
  EXPECT_NE(msg.find("actions have 1 value(s), bounce takes 2"), std::string::npos) << msg;
}

// ---- The recorder.

TEST(EpisodeRecorder, ClipsStopsAtTheLimitAndAtTheEnvsEnd) {
  const auto env = env::make_env("bounce", {{"max_episode_steps", "5"}});
  EpisodeRecorder rec(*env, 3);
  EXPECT_THROW(rec.step(std::vector<double>{0.0}), Error);  // not begun
  rec.begin(9);
  const std::vector<double> too_far = {7.0}, left = {-1.0};
  rec.step(too_far);
  rec.step(left);
  EXPECT_TRUE(rec.running());
  rec.step(left);
  EXPECT_FALSE(rec.running());  // max_steps
  EXPECT_FALSE(rec.last().done());
  EXPECT_EQ(rec.current().seed, 9u);
  EXPECT_EQ(rec.current().actions, (std::vector<std::vector<double>>{{1.0}, {-1.0}, {-1.0}}));
  EXPECT_THROW(rec.step(left), Error);  // finished

  EpisodeRecorder longer(*env, 100);
  longer.begin(9);
  while (longer.running()) longer.step(left);
  EXPECT_EQ(longer.current().actions.size(), 5u);  // the env's time limit
  EXPECT_TRUE(longer.last().truncated);
  EXPECT_THROW(EpisodeRecorder(*env, 0), Error);
}

}  // namespace
}  // namespace cdacn::teach
