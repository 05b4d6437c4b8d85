// Replay memory (thesis section VII, Algorithm 2, steps 2-3). Frames are hand-built so that
// their bytes encode (episode, step): every sampled stack is checked byte for byte against the
// stack FrameStack would have shown, derived here from (episode, step) alone, not from the
// memory's indices.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "agent/replay_memory.hpp"
#include "core/error.hpp"
#include "core/rng.hpp"

namespace cdacn::agent {
namespace {

constexpr std::int64_t kFrame = 8;  // bytes per test frame

// Frame `step` of episode `episode`: bytes 0-1 the episode, 2-3 the step, the rest a mix, so
// two different (episode, step) pairs (below 65536) never give the same frame.
std::vector<std::uint8_t> frame(int episode, int step) {
  std::vector<std::uint8_t> f(kFrame);
  f[0] = static_cast<std::uint8_t>(episode & 0xff);
  f[1] = static_cast<std::uint8_t>(episode >> 8);
  f[2] = static_cast<std::uint8_t>(step & 0xff);
  f[3] = static_cast<std::uint8_t>(step >> 8);
  for (std::int64_t j = 4; j < kFrame; ++j)
    f[j] = static_cast<std::uint8_t>(episode * 7 + step * 13 + j * 29 + 1);
  return f;
}

// What the test knows about each added transition.
struct Record {
  int episode, step;  // obs ends at frame `step`, next_obs at `step + 1`
  float action, reward;
  bool terminated;
};

// Drives a memory and keeps the records, indexed by transition serial.
struct Driver {
  PixelReplay& m;
  std::vector<Record> records{};
  int episode = -1, step = 0;

  void begin() {
    ++episode;
    step = 0;
    m.begin_episode(frame(episode, 0));
  }
  // One step; the action and reward encode the serial so they can be checked too.
  void add(bool terminated = false, bool truncated = false) {
    const auto t = static_cast<float>(records.size());
    const float action = -0.5f + 0.001f * t;
    const float reward = 2.0f * t + 0.25f;
    const float a[1] = {action};
    m.add(a, reward, terminated, truncated, frame(episode, step + 1));
    records.push_back({episode, step, action, reward, terminated});
    ++step;
  }
  // A whole episode of n transitions, ended by termination or truncation.
  void episode_of(int n, bool terminated) {
    begin();
    for (int i = 0; i < n; ++i) add(i == n - 1 && terminated, i == n - 1 && !terminated);
  }
};

// The stack FrameStack shows after frame `step`: frames max(step - k + 1 + j, 0), j = 0..k-1.
std::vector<std::uint8_t> expected_stack(int episode, int step, std::int64_t k) {
  std::vector<std::uint8_t> out;
  for (std::int64_t j = 0; j < k; ++j) {
    const auto f =
        frame(episode, std::max<int>(step - static_cast<int>(k) + 1 + static_cast<int>(j), 0));
    out.insert(out.end(), f.begin(), f.end());
  }
  return out;
}

// Checks every byte and field of every sample in `b` against the records.
void check_batch(const PixelReplay& m, const PixelReplay::Batch& b,
                 const std::vector<Record>& records) {
  const std::int64_t obs = m.observation_size();
  for (std::int64_t i = 0; i < b.size; ++i) {
    const std::int64_t t = b.index[i];
    ASSERT_GE(t, m.oldest());
    ASSERT_LT(t, m.added());
    ASSERT_GE(t, m.added() - m.capacity());
    const Record& r = records[static_cast<std::size_t>(t)];
    const std::vector<std::uint8_t> got_obs(b.obs.begin() + i * obs, b.obs.begin() + (i + 1) * obs);
    const std::vector<std::uint8_t> got_next(b.next_obs.begin() + i * obs,
                                             b.next_obs.begin() + (i + 1) * obs);
    ASSERT_EQ(got_obs, expected_stack(r.episode, r.step, m.stack())) << "obs of transition " << t;
    ASSERT_EQ(got_next, expected_stack(r.episode, r.step + 1, m.stack())) << "next_obs of " << t;
    ASSERT_EQ(b.action[i], r.action);
    ASSERT_EQ(b.reward[i], r.reward);
    ASSERT_EQ(b.terminated[i], r.terminated ? 1.0f : 0.0f);
  }
}

template <class F>
void expect_error(F&& f, const std::string& fragment) {
  try {
    f();
    ADD_FAILURE() << "no error, expected one containing: " << fragment;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "multi-line message: " << msg;
    EXPECT_EQ(msg.rfind("replay memory: ", 0), 0u) << msg;
  }
}

std::string saved(const PixelReplay& m) {
  std::ostringstream os;
  m.save(os);
  return os.str();
}

TEST(ReplayMemory, StackAtEpisodeStartRepeatsTheFirstFrame) {
  PixelReplay m(100, kFrame, 4, 1);
  Driver d{m};
  d.begin();
  d.add();  // step 0 -> 1
  Rng rng(1);
  PixelReplay::Batch b;
  m.sample(rng, 1, b);
  ASSERT_EQ(b.index[0], 0);
  // obs: four copies of frame 0; next_obs: 0, 0, 0, 1.
  const auto f0 = frame(0, 0), f1 = frame(0, 1);
  for (int j = 0; j < 4; ++j) {
    EXPECT_TRUE(std::equal(f0.begin(), f0.end(), b.obs.begin() + j * kFrame)) << j;
    EXPECT_TRUE(std::equal(j < 3 ? f0.begin() : f1.begin(), j < 3 ? f0.end() : f1.end(),
                           b.next_obs.begin() + j * kFrame))
        << j;
  }
  EXPECT_EQ(b.action[0], -0.5f);
  EXPECT_EQ(b.reward[0], 0.25f);
  EXPECT_EQ(b.terminated[0], 0.0f);
}

TEST(ReplayMemory, EveryTransitionOfShortAndLongEpisodesBeforeWrap) {
  PixelReplay m(1000, kFrame, 4, 1);
  Driver d{m};
  d.episode_of(1, true);   // one step, terminated
  d.episode_of(2, false);  // truncated
  d.episode_of(7, true);
  d.begin();
  for (int i = 0; i < 5; ++i) d.add();  // an episode in progress
  EXPECT_EQ(m.size(), 15);
  EXPECT_EQ(m.oldest(), 0);
  Rng rng(2);
  PixelReplay::Batch b;
  std::vector<int> seen(15);
  for (int i = 0; i < 100; ++i) {
    m.sample(rng, 32, b);
    check_batch(m, b, d.records);
    for (auto t : b.index) ++seen[static_cast<std::size_t>(t)];
  }
  for (int t = 0; t < 15; ++t) EXPECT_GT(seen[t], 0) << t;
}

TEST(ReplayMemory, TerminalFlagOnlyForTermination) {
  PixelReplay m(10, kFrame, 2, 1);
  Driver d{m};
  d.episode_of(2, true);   // serials 0, 1 (1 terminal)
  d.episode_of(2, false);  // serials 2, 3 (3 truncated)
  d.begin();
  // Both flags: terminated wins, no bootstrap.
  const float a[1] = {0.0f};
  m.add(a, 1.0f, true, true, frame(d.episode, 1));
  Rng rng(3);
  PixelReplay::Batch b;
  std::map<std::int64_t, float> flag;
  for (int i = 0; i < 50; ++i) {
    m.sample(rng, 8, b);
    for (std::int64_t j = 0; j < b.size; ++j) flag[b.index[j]] = b.terminated[j];
  }
  ASSERT_EQ(flag.size(), 5u);
  EXPECT_EQ(flag[0], 0.0f);
  EXPECT_EQ(flag[1], 1.0f);
  EXPECT_EQ(flag[2], 0.0f);
  EXPECT_EQ(flag[3], 0.0f);
  EXPECT_EQ(flag[4], 1.0f);
}

// Hand-derived retention: capacity 5, stack 2, reserve 1 -> 5 + 1 + 1 = 7 frame slots.
TEST(ReplayMemory, SizeBeforeAndAfterWrapHandDerived) {
  PixelReplay m(5, kFrame, 2, 1, 1);
  EXPECT_EQ(m.frame_slots(), 7);
  Driver d{m};
  d.begin();
  for (int n = 1; n <= 10; ++n) {
    d.add(n == 10, false);
    EXPECT_EQ(m.size(), std::min(n, 5)) << n;
  }
  // Frames 0..10 written, 4..10 held; transitions 5..9 need frames 4..10.
  EXPECT_EQ(m.oldest(), 5);
  d.begin();  // frame 11 overwrites frame 4, which transition 5's obs (frames 4, 5) needs
  EXPECT_EQ(m.size(), 4);
  EXPECT_EQ(m.oldest(), 6);
  d.add();  // frame 12 overwrites 5: transition 6 (frames 5, 6, 7) goes; 11 enters
  EXPECT_EQ(m.size(), 4);
  EXPECT_EQ(m.oldest(), 7);

  // Reserve 2 (8 slots): the same sequence keeps all 5.
  PixelReplay m2(5, kFrame, 2, 1, 2);
  Driver d2{m2};
  d2.begin();
  for (int n = 1; n <= 10; ++n) d2.add(n == 10, false);
  d2.begin();
  EXPECT_EQ(m2.size(), 5);
  d2.add();
  EXPECT_EQ(m2.size(), 5);
  EXPECT_EQ(m2.oldest(), 6);
}

// One-step episodes: 2 frames per transition. Capacity 6, stack 2, reserve R gives
// 6 + 1 + R slots; n >= 7 episodes hold frames 2n - slots .. 2n - 1 and transition i (frames
// 2i, 2i + 1) survives iff 2i >= 2n - slots: floor(slots / 2) of them, at most 6.
TEST(ReplayMemory, ShortEpisodesRetainWhatTheReserveAllows) {
  for (auto [reserve, kept] : {std::pair{1, 4}, {3, 5}, {5, 6}, {7, 6}}) {
    PixelReplay m(6, kFrame, 2, 1, reserve);
    Driver d{m};
    for (int n = 0; n < 20; ++n) d.episode_of(1, n % 2 == 0);
    EXPECT_EQ(m.size(), kept) << "reserve " << reserve;
    Rng rng(4);
    PixelReplay::Batch b;
    for (int i = 0; i < 20; ++i) {
      m.sample(rng, 16, b);
      check_batch(m, b, d.records);
    }
  }
}

// Random episode lengths, many wraps, stacks of 4: no sample ever mixes episodes or reads an
// overwritten frame (checked byte for byte), and nothing outside the newest `capacity`.
TEST(ReplayMemory, WraparoundNeverMixesEpisodesOrReadsOverwrittenFrames) {
  for (std::int64_t reserve : {1, 2, 4}) {
    PixelReplay m(13, kFrame, 4, 1, reserve);
    Driver d{m};
    Rng env(5), rng(6);
    PixelReplay::Batch b;
    for (int e = 0; e < 300; ++e) {
      const int len = 1 + static_cast<int>(env.below(9));
      d.begin();
      for (int i = 0; i < len; ++i) {
        const bool last = i == len - 1;
        // Some episodes are left unfinished (the next begin_episode abandons them).
        const std::uint64_t how = env.below(3);
        if (last && how == 2) break;
        d.add(last && how == 0, last && how == 1);
        ASSERT_LE(m.size(), 13);
        ASSERT_GE(m.size(), 1);
        m.sample(rng, 8, b);
        check_batch(m, b, d.records);
        if (HasFatalFailure()) return;
      }
    }
  }
}

// Default reserve, episodes of >= 20 transitions: exactly `capacity` retained once full.
TEST(ReplayMemory, CapacityRetainedOnceFull) {
  PixelReplay m(100, kFrame, 4, 1);
  EXPECT_EQ(m.episode_reserve(), 6);  // ceil(100 / 20) + 1
  EXPECT_EQ(m.frame_slots(), 109);
  Driver d{m};
  Rng env(7), rng(8);
  PixelReplay::Batch b;
  int full_checks = 0;
  while (d.records.size() < 3000) {
    const int len = 20 + static_cast<int>(env.below(26));
    d.begin();
    for (int i = 0; i < len; ++i) {
      d.add(i == len - 1 && env.below(2) == 0, i == len - 1);
      const auto added = static_cast<std::int64_t>(d.records.size());
      ASSERT_EQ(m.size(), std::min<std::int64_t>(added, 100)) << added;
      ++full_checks;
    }
    ASSERT_EQ(m.size(), std::min<std::int64_t>(static_cast<std::int64_t>(d.records.size()), 100));
    m.sample(rng, 32, b);
    check_batch(m, b, d.records);
  }
  EXPECT_GE(full_checks, 3000);
}

// Uniform over the sampleable suffix after a wrap: 20 sampleable of 53 added.
TEST(ReplayMemory, SamplingIsUniform) {
  PixelReplay m(20, kFrame, 3, 1);
  Driver d{m};
  d.begin();
  for (int i = 0; i < 53; ++i) d.add();
  ASSERT_EQ(m.size(), 20);
  ASSERT_EQ(m.oldest(), 33);
  Rng rng(9);
  PixelReplay::Batch b;
  constexpr int kDraws = 200000;
  std::map<std::int64_t, int> count;
  for (int i = 0; i < kDraws / 100; ++i) {
    m.sample(rng, 100, b);
    for (auto t : b.index) ++count[t];
  }
  ASSERT_EQ(count.size(), 20u);
  EXPECT_EQ(count.begin()->first, 33);
  EXPECT_EQ(count.rbegin()->first, 52);
  // Binomial(200000, 1/20): mean 10000, sd 97.5; 5 sd bounds. Chi-square, 19 dof: 99.9% < 43.8.
  double chi2 = 0;
  for (auto [t, c] : count) {
    EXPECT_NEAR(c, 10000, 490) << t;
    chi2 += (c - 10000.0) * (c - 10000.0) / 10000.0;
  }
  EXPECT_LT(chi2, 43.8);
}

TEST(ReplayMemory, SampleOneCallPerSampleOfRngBelow) {
  PixelReplay m(20, kFrame, 3, 1);
  Driver d{m};
  d.begin();
  for (int i = 0; i < 53; ++i) d.add();
  Rng rng(10), mirror(10);
  PixelReplay::Batch b;
  m.sample(rng, 16, b);
  for (int i = 0; i < 16; ++i)
    EXPECT_EQ(b.index[i], 33 + static_cast<std::int64_t>(mirror.below(20)));
  EXPECT_EQ(rng.state(), mirror.state());
}

TEST(ReplayMemory, BatchBuffersAreReused) {
  PixelReplay m(20, kFrame, 4, 2);
  m.begin_episode(frame(0, 0));
  const float a[2] = {0.1f, -0.2f};
  m.add(a, 1.0f, false, false, frame(0, 1));
  Rng rng(11);
  PixelReplay::Batch b;
  m.sample(rng, 32, b);
  EXPECT_EQ(b.size, 32);
  EXPECT_EQ(b.obs.size(), 32u * 4 * kFrame);
  EXPECT_EQ(b.next_obs.size(), 32u * 4 * kFrame);
  EXPECT_EQ(b.action.size(), 64u);
  EXPECT_EQ(b.reward.size(), 32u);
  EXPECT_EQ(b.terminated.size(), 32u);
  EXPECT_EQ(b.index.size(), 32u);
  EXPECT_EQ(b.action[1], -0.2f);
  const void* pointers[] = {b.obs.data(),    b.next_obs.data(),   b.action.data(),
                            b.reward.data(), b.terminated.data(), b.index.data()};
  for (int i = 0; i < 10; ++i) m.sample(rng, 32, b);
  const void* after[] = {b.obs.data(),    b.next_obs.data(),   b.action.data(),
                         b.reward.data(), b.terminated.data(), b.index.data()};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(pointers[i], after[i]) << i;
}

TEST(ReplayMemory, LowDimensionalFloatStates) {
  StateReplay m(50, 3, 1, 2);
  auto state = [](int e, int s) {
    return std::vector<float>{static_cast<float>(e), static_cast<float>(s), e * 1000.0f + s + 0.5f};
  };
  std::vector<std::pair<int, int>> rec;
  for (int e = 0; e < 10; ++e) {
    m.begin_episode(state(e, 0));
    for (int s = 0; s < 9; ++s) {
      const float a[2] = {static_cast<float>(e), static_cast<float>(s)};
      m.add(a, 0.0f, s == 8, false, state(e, s + 1));
      rec.push_back({e, s});
    }
  }
  // 90 added, 10 frames per episode; reserve 4 -> 54 slots hold frames 46..99: transitions
  // 6..8 of episode 4 and all of episodes 5..9 (the 9-step episodes exceed the default
  // reserve's 20-step assumption, so 2 of the 50 are lost).
  EXPECT_EQ(m.frame_slots(), 54);
  EXPECT_EQ(m.size(), 48);
  Rng rng(12);
  StateReplay::Batch b;
  for (int i = 0; i < 20; ++i) {
    m.sample(rng, 16, b);
    for (std::int64_t j = 0; j < 16; ++j) {
      const auto [e, s] = rec[static_cast<std::size_t>(b.index[j])];
      EXPECT_EQ(std::vector<float>(b.obs.begin() + 3 * j, b.obs.begin() + 3 * j + 3), state(e, s));
      EXPECT_EQ(std::vector<float>(b.next_obs.begin() + 3 * j, b.next_obs.begin() + 3 * j + 3),
                state(e, s + 1));
      EXPECT_EQ(b.action[2 * j], e);
      EXPECT_EQ(b.action[2 * j + 1], s);
      EXPECT_EQ(b.terminated[j], s == 8 ? 1.0f : 0.0f);
    }
  }
}

TEST(ReplayMemory, ErrorsForEveryBadCall) {
  expect_error([] { PixelReplay(0, kFrame, 4, 1); }, "capacity must be in [1, ");
  expect_error([] { PixelReplay(-5, kFrame, 4, 1); }, "capacity");
  expect_error([] { PixelReplay(10, 0, 4, 1); }, "frame_size must be in [1, ");
  expect_error([] { PixelReplay(10, kFrame, 0, 1); }, "stack must be in [1, 64], got 0");
  expect_error([] { PixelReplay(10, kFrame, 65, 1); }, "stack must be in [1, 64], got 65");
  expect_error([] { PixelReplay(10, kFrame, 4, 0); }, "action_dim must be in [1, 4096], got 0");
  expect_error([] { PixelReplay(10, kFrame, 4, 1, 0); },
               "episode_reserve must be in [1, 11], got 0");
  expect_error([] { PixelReplay(10, kFrame, 4, 1, 12); }, "episode_reserve");
  expect_error([] { PixelReplay(std::numeric_limits<std::int64_t>::max(), kFrame, 4, 1); },
               "capacity");
  expect_error([] { (void)PixelReplay::bytes_for(10, -1, 4, 1); }, "frame_size");

  PixelReplay m(10, kFrame, 2, 2);
  const float a[2] = {0.0f, 0.0f};
  const auto f = frame(0, 1);
  Rng rng(13);
  PixelReplay::Batch b;
  expect_error([&] { m.add(a, 0.0f, false, false, f); }, "add() before begin_episode()");
  expect_error([&] { m.sample(rng, 4, b); }, "sample() from an empty memory");
  expect_error([&] { m.begin_episode(std::vector<std::uint8_t>(kFrame - 1)); },
               "begin_episode(): first frame has 7 elements, expected 8");
  m.begin_episode(frame(0, 0));
  expect_error([&] { m.sample(rng, 4, b); }, "sample() from an empty memory");
  const float short_a[1] = {0.0f};
  const float nan_a[2] = {0.0f, std::nanf("")};
  const float inf_a[2] = {-INFINITY, 0.0f};
  expect_error([&] { m.add(short_a, 0.0f, false, false, f); },
               "add(): action has 1 elements, expected 2");
  expect_error([&] { m.add(nan_a, 0.0f, false, false, f); }, "action[1] is not finite");
  expect_error([&] { m.add(inf_a, 0.0f, false, false, f); }, "action[0] is not finite");
  expect_error([&] { m.add(a, std::nanf(""), false, false, f); }, "reward is not finite");
  expect_error([&] { m.add(a, INFINITY, false, false, f); }, "reward is not finite");
  expect_error([&] { m.add(a, 0.0f, false, false, std::vector<std::uint8_t>(kFrame + 1)); },
               "add(): next frame has 9 elements, expected 8");
  EXPECT_EQ(m.size(), 0);  // none of the failed calls stored anything
  m.add(a, 0.0f, true, false, f);
  EXPECT_EQ(m.size(), 1);
  expect_error([&] { m.add(a, 0.0f, false, false, frame(0, 2)); }, "after the episode ended");
  expect_error([&] { m.sample(rng, 0, b); }, "batch must be >= 1, got 0");
  m.begin_episode(frame(1, 0));
  m.add(a, 0.0f, false, true, frame(1, 1));
  expect_error([&] { m.add(a, 0.0f, false, false, frame(1, 2)); }, "after the episode ended");
  EXPECT_EQ(m.size(), 2);
  // The failed calls left the memory consistent: it samples the two transitions correctly.
  m.sample(rng, 16, b);
  for (std::int64_t i = 0; i < 16; ++i) {
    const int e = static_cast<int>(b.index[i]);
    const auto expect = expected_stack(e, 1, 2);
    EXPECT_TRUE(std::equal(expect.begin(), expect.end(), b.next_obs.begin() + i * 2 * kFrame));
  }

  StateReplay s(10, 2, 1, 1);
  const float nan_state[2] = {0.0f, std::nanf("")};
  const float ok_state[2] = {0.0f, 1.0f};
  expect_error([&] { s.begin_episode(nan_state); }, "first frame element 1 is not finite");
  s.begin_episode(ok_state);
  expect_error([&] { s.add(short_a, 0.0f, false, false, nan_state); },
               "next frame element 1 is not finite");
}

// A wrapped memory with an episode in progress, for the checkpoint tests.
void fill_for_checkpoint(Driver& d) {
  d.episode_of(5, true);
  d.episode_of(3, false);
  d.episode_of(9, true);
  d.begin();
  for (int i = 0; i < 4; ++i) d.add();
}

template <class T>
void expect_same_batches(const ReplayMemory<T>& a, const ReplayMemory<T>& b, std::uint64_t seed) {
  Rng ra(seed), rb(seed);
  typename ReplayMemory<T>::Batch x, y;
  for (int i = 0; i < 5; ++i) {
    a.sample(ra, 16, x);
    b.sample(rb, 16, y);
    EXPECT_EQ(x.index, y.index);
    EXPECT_EQ(x.obs, y.obs);
    EXPECT_EQ(x.next_obs, y.next_obs);
    EXPECT_EQ(x.action, y.action);
    EXPECT_EQ(x.reward, y.reward);
    EXPECT_EQ(x.terminated, y.terminated);
  }
}

TEST(ReplayMemory, SaveLoadRoundTrip) {
  PixelReplay m(12, kFrame, 3, 1, 2);
  Driver d{m};
  fill_for_checkpoint(d);
  ASSERT_GT(m.oldest(), 0);  // wrapped
  const std::string bytes = saved(m);

  PixelReplay loaded(12, kFrame, 3, 1, 2);
  Driver other{loaded};
  other.episode_of(2, true);  // different contents, replaced by load
  std::istringstream is(bytes);
  loaded.load(is);
  EXPECT_EQ(loaded.size(), m.size());
  EXPECT_EQ(loaded.oldest(), m.oldest());
  EXPECT_EQ(loaded.added(), m.added());
  EXPECT_EQ(saved(loaded), bytes);
  expect_same_batches(m, loaded, 14);
  {
    Rng rng(15);
    PixelReplay::Batch b;
    loaded.sample(rng, 64, b);
    check_batch(loaded, b, d.records);
  }

  // The ring positions and the episode in progress came back too: continuing both the same
  // way keeps them identical (and correct).
  Driver resumed{loaded, d.records, d.episode, d.step};
  d.add();
  resumed.add();
  d.add(false, true);
  resumed.add(false, true);
  d.episode_of(6, true);
  resumed.episode_of(6, true);
  EXPECT_EQ(saved(loaded), saved(m));
  expect_same_batches(m, loaded, 16);
  Rng rng(17);
  PixelReplay::Batch b;
  loaded.sample(rng, 64, b);
  check_batch(loaded, b, resumed.records);

  // An empty memory round-trips too, and a loaded memory in the "episode ended" state still
  // refuses add() until begin_episode().
  PixelReplay empty(12, kFrame, 3, 1, 2), empty2(12, kFrame, 3, 1, 2);
  std::istringstream es(saved(empty));
  empty2.load(es);
  EXPECT_EQ(empty2.size(), 0);
  const float a[1] = {0.0f};
  expect_error([&] { empty2.add(a, 0.0f, false, false, frame(0, 1)); }, "before begin_episode()");
  std::istringstream ms(saved(m));
  empty2.load(ms);
  expect_error([&] { empty2.add(a, 0.0f, false, false, frame(0, 1)); }, "after the episode ended");
}

TEST(ReplayMemory, LoadRejectsTruncatedAndCorruptInputWithoutChangingTheMemory) {
  PixelReplay m(12, kFrame, 3, 1, 2);
  Driver d{m};
  fill_for_checkpoint(d);
  const std::string good = saved(m);

  PixelReplay target(12, kFrame, 3, 1, 2);
  Driver t{target};
  t.episode_of(4, false);
  const std::string before = saved(target);

  for (std::size_t n = 0; n < good.size(); ++n) {
    std::istringstream is(good.substr(0, n));
    EXPECT_THROW(target.load(is), Error) << "prefix of " << n << " bytes";
  }
  expect_error(
      [&] {
        std::istringstream is(good.substr(0, good.size() - 1));
        target.load(is);
      },
      "truncated");
  // Every single flipped byte is caught (header checks, validation, or the checksum).
  for (std::size_t i = 0; i < good.size(); ++i) {
    std::string bad = good;
    bad[i] = static_cast<char>(bad[i] ^ 0x10);
    std::istringstream is(bad);
    EXPECT_THROW(target.load(is), Error) << "byte " << i;
  }
  std::string bad = good;
  bad[good.size() - 20] ^= 1;  // inside the last transition's fields or frames
  expect_error(
      [&] {
        std::istringstream is(bad);
        target.load(is);
      },
      "corrupt checkpoint");
  bad = good;
  bad[0] = 'X';
  expect_error(
      [&] {
        std::istringstream is(bad);
        target.load(is);
      },
      "bad magic");
  EXPECT_EQ(saved(target), before);
}

TEST(ReplayMemory, LoadRejectsMismatchedSizesAndType) {
  PixelReplay m(12, kFrame, 3, 1, 2);
  Driver d{m};
  fill_for_checkpoint(d);
  const std::string good = saved(m);
  auto load_into = [&](auto& target) {
    std::istringstream is(good);
    target.load(is);
  };
  PixelReplay cap(13, kFrame, 3, 1, 2), size(12, kFrame + 1, 3, 1, 2), stack(12, kFrame, 4, 1, 2),
      act(12, kFrame, 3, 2, 2), reserve(12, kFrame, 3, 1, 3);
  StateReplay floats(12, kFrame, 3, 1, 2);
  expect_error([&] { load_into(cap); }, "checkpoint has capacity 12, this memory 13");
  expect_error([&] { load_into(size); }, "checkpoint has frame_size 8, this memory 9");
  expect_error([&] { load_into(stack); }, "checkpoint has stack 3, this memory 4");
  expect_error([&] { load_into(act); }, "checkpoint has action_dim 1, this memory 2");
  expect_error([&] { load_into(reserve); }, "checkpoint has episode_reserve 2, this memory 3");
  expect_error([&] { load_into(floats); }, "checkpoint holds uint8 frames, this memory float32");
  EXPECT_EQ(cap.size(), 0);
  EXPECT_EQ(floats.size(), 0);
}

// replay.bin files written before the format moved to replay_file.cpp, byte for byte: the
// pixel memory has wrapped its frame ring and has an episode in progress, the state memory
// ended its episode by truncation. Checkpoints of earlier runs must keep loading, and the same
// memory must keep saving to the same bytes (docs/replay.md, "Checkpoints").
const unsigned char kPixelV1[] = {
    0x43, 0x44, 0x41, 0x43, 0x4e, 0x52, 0x50, 0x4d, 0x01, 0x00, 0x00, 0x00, 0x04, 0x03, 0x02,
    0x01, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x06, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x04, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x04, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x11, 0xc7, 0x12, 0xc6, 0x13, 0xc5, 0x20, 0xc8,
    0x21, 0xc7, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x40, 0x3f, 0x00, 0x00, 0x90, 0x40, 0x01, 0x04, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0xbf, 0x00, 0x00, 0x00, 0xc0, 0x00, 0x17, 0x93, 0xb9, 0xee, 0x37, 0x7d, 0x90, 0x21,
};
const unsigned char kStateV1[] = {
    0x43, 0x44, 0x41, 0x43, 0x4e, 0x52, 0x50, 0x4d, 0x01, 0x00, 0x00, 0x00, 0x04, 0x03, 0x02, 0x01,
    0x02, 0x00, 0x00, 0x00, 0x04, 0x00, 0x00, 0x00, 0x04, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x03, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x00, 0x00, 0x40, 0x40, 0x00, 0x00, 0x00,
    0x3f, 0x00, 0x00, 0x80, 0xbf, 0x00, 0x00, 0x80, 0x40, 0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00,
    0xc0, 0x00, 0x00, 0xa0, 0x40, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0xcd, 0xcc, 0xcc, 0x3d, 0xcd, 0xcc, 0x4c, 0xbe, 0x00, 0x00, 0x40,
    0x3f, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0xcd, 0xcc, 0x4c, 0x3e, 0xcd, 0xcc, 0xcc, 0xbe, 0x00, 0x00, 0xc0, 0x3f, 0x00, 0xda,
    0x1c, 0xf5, 0x3d, 0xe1, 0x20, 0xdf, 0x86,
};

// The memories those files hold, built by the same calls that wrote them.
PixelReplay golden_pixel_memory() {
  PixelReplay p(3, 2, 2, 1, 1);
  std::uint8_t f[2];
  auto fr = [&](int e, int s) {
    f[0] = static_cast<std::uint8_t>(16 * e + s);
    f[1] = static_cast<std::uint8_t>(200 - s);
    return std::span<const std::uint8_t>(f, 2);
  };
  p.begin_episode(fr(1, 0));
  for (int s = 1; s <= 3; ++s) {
    const float a = 0.25f * s;
    p.add({&a, 1}, 1.5f * s, s == 3, false, fr(1, s));
  }
  p.begin_episode(fr(2, 0));
  const float a = -0.5f;
  p.add({&a, 1}, -2.0f, false, false, fr(2, 1));
  return p;
}

StateReplay golden_state_memory() {
  StateReplay q(4, 3, 1, 2);
  float g[3];
  auto st = [&](int s) {
    g[0] = 0.5f * s;
    g[1] = -1.0f * s;
    g[2] = 3.0f + s;
    return std::span<const float>(g, 3);
  };
  q.begin_episode(st(0));
  for (int s = 1; s <= 2; ++s) {
    const float a[2] = {0.1f * s, -0.2f * s};
    q.add({a, 2}, 0.75f * s, false, s == 2, st(s));
  }
  return q;
}

template <class T>
void expect_golden(const ReplayMemory<T>& built, const unsigned char* bytes, std::size_t n) {
  const std::string golden(reinterpret_cast<const char*>(bytes), n);
  std::ostringstream os;
  built.save(os);
  EXPECT_EQ(os.str(), golden) << "the same memory no longer saves to the same bytes";

  ReplayMemory<T> loaded(built.capacity(), built.frame_size(), built.stack(), built.action_dim(),
                         built.episode_reserve());
  std::istringstream is(golden);
  loaded.load(is);
  EXPECT_EQ(loaded.oldest(), built.oldest());
  EXPECT_EQ(loaded.added(), built.added());
  std::ostringstream again;
  loaded.save(again);
  EXPECT_EQ(again.str(), golden);
  expect_same_batches(built, loaded, 21);
}

TEST(ReplayMemory, FilesOfTheFirstFormatVersionLoadAndSaveUnchanged) {
  const PixelReplay p = golden_pixel_memory();
  ASSERT_GT(p.oldest(), 0);  // wrapped: the file holds only the newest frames
  expect_golden(p, kPixelV1, sizeof kPixelV1);
  expect_golden(golden_state_memory(), kStateV1, sizeof kStateV1);

  // Hand-checked fields of the pixel file: magic, version 1, byte-order mark, uint8, size 1,
  // capacity 3, then after the 5 sizes and 4 counters the phase "episode open".
  const std::string head(reinterpret_cast<const char*>(kPixelV1), 20);
  EXPECT_EQ(head.substr(0, 8), "CDACNRPM");
  EXPECT_EQ(kPixelV1[8], 1);
  EXPECT_EQ(kPixelV1[12], 0x04);
  EXPECT_EQ(kPixelV1[16], 1);
  EXPECT_EQ(kPixelV1[20], 1);
  EXPECT_EQ(kPixelV1[24], 3);
  EXPECT_EQ(kPixelV1[24 + 9 * 8], 1);
}

// bytes(): frame ring + 25 bytes of metadata per transition slot (two int64 serials, a float
// action, a float reward, a byte flag) with one action dimension.
TEST(ReplayMemory, BytesFormula) {
  PixelReplay m(10, 84 * 84, 4, 1);
  EXPECT_EQ(m.episode_reserve(), 2);  // ceil(10 / 20) + 1
  EXPECT_EQ(m.frame_slots(), 15);     // 10 + 3 + 2
  EXPECT_EQ(m.bytes(), 15 * 7056 + 10 * 25);
  EXPECT_EQ(PixelReplay::bytes_for(10, 84 * 84, 4, 1), m.bytes());
  StateReplay s(10, 6, 1, 3, 4);
  EXPECT_EQ(s.bytes(), (10 + 0 + 4) * 6 * 4 + 10 * (16 + 12 + 4 + 1));
  // The default (docs/replay.md, "Memory"): 100k pixel transitions, stack 4 -> 105,004 frames,
  // 743.4 MB.
  EXPECT_EQ(PixelReplay::default_episode_reserve(100000), 5001);
  EXPECT_EQ(PixelReplay::bytes_for(100000, 84 * 84, 4, 1), 105004LL * 7056 + 100000LL * 25);
  EXPECT_EQ(PixelReplay::bytes_for(100000, 84 * 84, 4, 1), 743408224LL);
  EXPECT_LE(PixelReplay::bytes_for(100000, 84 * 84, 4, 1), 800000000LL);
}

}  // namespace
}  // namespace cdacn::agent
