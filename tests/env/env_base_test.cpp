// The behaviour every environment inherits from env::Env: action validation and clipping,
// time-limit truncation vs termination, refusing to step a finished episode, seeding.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/error.hpp"
#include "env/env.hpp"
#include "env/env_checker.hpp"
#include "env/frame_stack.hpp"

namespace cdacn::env {
namespace {

// Two action dimensions; state x moves by the (clipped) action; terminates when x >= 10.
class Probe final : public Env {
 public:
  explicit Probe(std::int64_t limit = 5) : Env(make_spec(limit)) {}
  static EnvSpec make_spec(std::int64_t limit) {
    EnvSpec s;
    s.name = "probe";
    s.observation = {{-100.0}, {100.0}};
    s.observation_names = {"x"};
    s.action_dim = 2;
    s.max_episode_steps = limit;
    s.physical_state_names = {"x"};
    s.rgb_width = s.rgb_height = 4;
    return s;
  }
  void observe(std::span<float> out) const override { out[0] = static_cast<float>(x); }
  void render_gray(std::span<std::uint8_t> out) const override {
    std::fill(out.begin(), out.end(), static_cast<std::uint8_t>(static_cast<int>(x) & 255));
  }
  render::RgbImage render_rgb() const override { return render::RgbImage(4, 4); }
  std::vector<double> physical_state() const override { return {x}; }

  double x = 0;
  double last_a0 = 0, last_a1 = 0;

 protected:
  void reset_impl() override { x = rng().uniform(-1.0, 1.0); }
  Outcome step_impl(std::span<const double> a) override {
    last_a0 = a[0];
    last_a1 = a[1];
    x += a[0] + a[1];
    return {a[0], x >= 10};
  }
  void set_physical_state_impl(std::span<const double> s) override { x = s[0]; }
};

TEST(Env, ClipsActionsToTheUnitBox) {
  Probe p;
  p.reset(0);
  const double a[2] = {3.5, -1e9};
  p.step(a);
  EXPECT_EQ(p.last_a0, 1.0);
  EXPECT_EQ(p.last_a1, -1.0);
  const double b[2] = {0.25, -0.5};
  const auto r = p.step(b);
  EXPECT_EQ(p.last_a0, 0.25);
  EXPECT_EQ(p.last_a1, -0.5);
  EXPECT_EQ(r.reward, 0.25);
}

TEST(Env, RejectsNonFiniteAndWrongLengthActions) {
  Probe p;
  p.reset(0);
  const double x0 = p.x;
  const double nan_a[2] = {0.0, std::numeric_limits<double>::quiet_NaN()};
  const double inf_a[2] = {-std::numeric_limits<double>::infinity(), 0.0};
  const double one[1] = {0.0};
  const double three[3] = {0.0, 0.0, 0.0};
  try {
    p.step(nan_a);
    FAIL() << "NaN action accepted";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "probe: action[1] is not finite");
  }
  EXPECT_THROW(p.step(inf_a), Error);
  try {
    p.step(one);
    FAIL() << "short action accepted";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "probe: action needs 2 value(s), got 1");
  }
  EXPECT_THROW(p.step(three), Error);
  EXPECT_EQ(p.x, x0);  // no rejected action moved the state
  EXPECT_EQ(p.elapsed_steps(), 0);
}

TEST(Env, TimeLimitTruncatesAndDoesNotTerminate) {
  Probe p(3);
  p.reset(0);
  p.set_physical_state(std::vector<double>{0.0});
  const double a[2] = {0.0, 0.0};
  EXPECT_FALSE(p.step(a).done());
  EXPECT_FALSE(p.step(a).done());
  const auto r = p.step(a);
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_TRUE(p.episode_over());
  EXPECT_THROW(p.step(a), Error);  // finished episode: reset first
  p.reset();
  EXPECT_EQ(p.elapsed_steps(), 0);
  EXPECT_NO_THROW(p.step(a));
}

TEST(Env, TerminationOnTheLastStepIsNotATruncation) {
  Probe p(2);
  p.reset(0);
  p.set_physical_state(std::vector<double>{8.0});
  const double a[2] = {1.0, 1.0};
  EXPECT_FALSE(p.step(std::vector<double>{0.0, 0.0}).done());
  const auto r = p.step(a);  // x = 10 at the time limit
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
}

TEST(Env, StepBeforeResetIsAnError) {
  Probe p;
  const double a[2] = {0.0, 0.0};
  EXPECT_THROW(p.step(a), Error);
}

TEST(Env, SeedingIsPerInstanceAndReproducible) {
  Probe a, b, c;
  a.reset(5);
  b.reset(5);
  c.reset(6);
  EXPECT_EQ(a.x, b.x);
  EXPECT_NE(a.x, c.x);
  // Successive resets continue the stream: a new episode differs from the first.
  const double first = a.x;
  a.reset();
  EXPECT_NE(a.x, first);
  a.reset(5);
  EXPECT_EQ(a.x, first);
}

TEST(Env, SetPhysicalStateValidates) {
  Probe p;
  p.reset(0);
  EXPECT_THROW(p.set_physical_state(std::vector<double>{1.0, 2.0}), Error);
  EXPECT_THROW(p.set_physical_state(std::vector<double>{std::nan("")}), Error);
  p.set_physical_state(std::vector<double>{4.0});
  EXPECT_EQ(p.physical_state(), std::vector<double>{4.0});
}

TEST(FrameStack, KeepsTheLastFourFramesOldestFirst) {
  Probe p(100);
  FrameStack fs(p, 4);
  fs.reset(0);
  p.set_physical_state(std::vector<double>{1.0});
  fs.refill();
  std::vector<std::uint8_t> obs(fs.size());
  fs.observe(obs);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(obs[i * kPixelCount], 1) << "slot " << i;
  // Each step adds 1 (a = {1, 0}): frames become 2, 3, 4, 5, 6.
  const double a[2] = {1.0, 0.0};
  for (int s = 0; s < 5; ++s) fs.step(a);
  fs.observe(obs);
  EXPECT_EQ(obs[0 * kPixelCount], 3);
  EXPECT_EQ(obs[1 * kPixelCount], 4);
  EXPECT_EQ(obs[2 * kPixelCount], 5);
  EXPECT_EQ(obs[3 * kPixelCount + kPixelCount - 1], 6);
  EXPECT_EQ(fs.latest()[0], 6);
  // A reset fills every slot with the new first frame.
  fs.reset(0);
  fs.observe(obs);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(obs[i * kPixelCount], obs[0]);
}

TEST(FrameStack, RejectsBadSizes) {
  Probe p;
  EXPECT_THROW(FrameStack(p, 0), Error);
  FrameStack fs(p, 2);
  fs.reset(0);
  std::vector<std::uint8_t> wrong(kPixelCount);
  EXPECT_THROW(fs.observe(wrong), Error);
}

// An environment that breaks its own spec: the checker must catch it.
class Liar final : public Env {
 public:
  explicit Liar(int mode) : Env(Probe::make_spec(50)), mode_(mode) {}
  void observe(std::span<float> out) const override {
    out[0] = (mode_ == 0 && t_ > 10) ? 1000.0f : static_cast<float>(t_);
  }
  void render_gray(std::span<std::uint8_t> out) const override {
    std::fill(out.begin(), out.end(), 0);
  }
  render::RgbImage render_rgb() const override { return render::RgbImage(4, 4); }
  std::vector<double> physical_state() const override { return {double(t_)}; }

 protected:
  // Mode 1 ignores the seed: each reset starts one further than the last.
  void reset_impl() override { t_ = mode_ == 1 ? resets_++ : 0; }
  Outcome step_impl(std::span<const double>) override {
    ++t_;
    return {mode_ == 2 && t_ == 20 ? std::nan("") : 0.0, false};
  }
  void set_physical_state_impl(std::span<const double>) override {}

 private:
  int mode_;
  int t_ = 0;
  int resets_ = 0;
};

TEST(EnvChecker, PassesAWellBehavedEnvAndCountsEpisodes) {
  Probe p(50);
  const auto rep = check_env(p, {.steps = 1000, .seed = 3, .render_every = 1});
  EXPECT_EQ(rep.steps, 1000);
  EXPECT_GE(rep.episodes, 1000 / 50);
}

TEST(EnvChecker, CatchesObservationsOutsideTheSpec) {
  Liar l(0);
  EXPECT_THROW(check_env(l, {.steps = 100}), Error);
}

TEST(EnvChecker, CatchesIrreproducibleResets) {
  Liar l(1);
  try {
    check_env(l, {.steps = 5});
    FAIL() << "irreproducible reset not caught";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("reset(seed)"), std::string::npos) << e.what();
  }
}

TEST(EnvChecker, CatchesNonFiniteRewards) {
  Liar l(2);
  try {
    check_env(l, {.steps = 100});
    FAIL() << "NaN reward not caught";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("reward is not finite"), std::string::npos);
  }
}

}  // namespace
}  // namespace cdacn::env
