// ParamSet (settings tables) and Rng (per-instance, platform-independent randomness).
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "core/error.hpp"
#include "core/params.hpp"
#include "core/rng.hpp"
#include "core/text.hpp"
#include "test_util.hpp"

namespace cdacn {
namespace {

struct Demo {
  double dt = 0.05;
  std::int64_t steps = 100;
  bool flag = false;
  std::string mode = "book";
  ParamSet params() {
    ParamSet p("demo");
    p.real("dt", dt, 1e-5, 1.0, "time step")
        .integer("steps", steps, 1, 1000, "episode length")
        .boolean("flag", flag, "a switch")
        .choice("mode", mode, {"book", "nips"}, "dynamics");
    return p;
  }
};

TEST(ParamSet, SetsEachKind) {
  Demo d;
  auto p = d.params();
  p.set("dt", "0.2");
  p.set("steps", "7");
  p.set("flag", "true");
  p.set("mode", "nips");
  EXPECT_DOUBLE_EQ(d.dt, 0.2);
  EXPECT_EQ(d.steps, 7);
  EXPECT_TRUE(d.flag);
  EXPECT_EQ(d.mode, "nips");
  EXPECT_EQ(p.get("steps"), "7");
  EXPECT_EQ(p.get("dt"), "0.2");  // shortest text that round-trips exactly
  p.set("dt", "0.1234567890123456");
  EXPECT_EQ(std::stod(p.get("dt")), 0.1234567890123456);
}

TEST(ParamSet, RejectsBadInputWithTheKeyInTheMessage) {
  Demo d;
  auto p = d.params();
  auto expect_error = [&](const char* k, const char* v, const char* fragment) {
    try {
      p.set(k, v);
      ADD_FAILURE() << "no error for " << k << "=" << v;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_error("dtt", "1", "unknown demo setting 'dtt' (known: dt, steps, flag, mode)");
  expect_error("dt", "nan", "must be finite");
  expect_error("dt", "inf", "must be finite");
  expect_error("dt", "0", "outside");
  expect_error("dt", "2", "outside");
  expect_error("dt", "0.1x", "not a number");
  expect_error("dt", "", "not a number");
  expect_error("steps", "1.5", "not an integer");
  expect_error("steps", "0", "outside");
  expect_error("flag", "yes", "not true or false");
  expect_error("mode", "other", "not one of book|nips");
  // Nothing was changed by the failed attempts.
  EXPECT_DOUBLE_EQ(d.dt, 0.05);
  EXPECT_EQ(d.steps, 100);
  EXPECT_EQ(d.mode, "book");
}

// A number too large for its type is out of range, not "not a number" / "not an integer".
TEST(ParamSet, ANumberBeyondItsTypeIsOutOfRange) {
  Demo d;
  auto p = d.params();
  EXPECT_EQ(testing::error_of([&] { p.set("steps", "9223372036854775808"); }),
            "demo setting 'steps': 9223372036854775808 is out of range (outside [1, 1000])");
  EXPECT_EQ(testing::error_of([&] { p.set("steps", "-99999999999999999999"); }),
            "demo setting 'steps': -99999999999999999999 is out of range (outside [1, 1000])");
  EXPECT_EQ(testing::error_of([&] { p.set("dt", "1e400"); }),
            "demo setting 'dt': 1e400 is out of the range of a double (outside [1e-05, 1])");
  EXPECT_EQ(testing::error_of([&] { p.set("steps", "99x"); }),
            "demo setting 'steps': '99x' is not an integer");
  EXPECT_EQ(d.steps, 100);
}

TEST(ParamSet, TellsEachKeysKind) {
  Demo d;
  const auto p = d.params();
  EXPECT_EQ(p.kind("dt"), ParamSet::Kind::Real);
  EXPECT_EQ(p.kind("steps"), ParamSet::Kind::Integer);
  EXPECT_EQ(p.kind("flag"), ParamSet::Kind::Boolean);
  EXPECT_EQ(p.kind("mode"), ParamSet::Kind::Choice);
  EXPECT_THROW(p.kind("nope"), Error);
  EXPECT_EQ(kind_text(ParamSet::Kind::Integer), "an integer");
}

TEST(ParamSet, ApplyOverridesInOrderAndExportJson) {
  Demo d;
  d.params().apply({{"steps", "5"}, {"steps", "6"}, {"mode", "nips"}});
  EXPECT_EQ(d.steps, 6);
  const auto j = d.params().to_json();
  EXPECT_EQ(j["steps"], 6);
  EXPECT_EQ(j["mode"], "nips");
  EXPECT_DOUBLE_EQ(j["dt"].get<double>(), 0.05);
  EXPECT_EQ(d.params().describe().size(), 4u);
}

enum class Colour { Red, Green };
const Names<Colour>& colour_names() {
  static const Names<Colour> names("colour", {{"red", Colour::Red}, {"green", Colour::Green}});
  return names;
}

TEST(Names, ParseAndNameAreInversesAndUnknownNamesListTheKnownOnes) {
  EXPECT_EQ(colour_names().parse("green"), Colour::Green);
  EXPECT_EQ(colour_names().name(Colour::Red), "red");
  EXPECT_EQ(colour_names().labels(), (std::vector<std::string>{"red", "green"}));
  try {
    colour_names().parse("Red");  // names are exact
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "unknown colour 'Red' (known: red, green)");
  }
}

TEST(ParamSet, AnEnumFieldIsSetReadAndExportedByItsNames) {
  struct Cfg {
    Colour colour = Colour::Red;
  } cfg;
  ParamSet p("test");
  p.choice("a.colour", cfg.colour, colour_names(), "a colour");
  EXPECT_EQ(p.get("a.colour"), "red");
  p.set("a.colour", "green");
  EXPECT_EQ(cfg.colour, Colour::Green);
  EXPECT_EQ(p.to_json()["a.colour"], "green");
  EXPECT_EQ(p.range("a.colour"), "red|green");
  EXPECT_EQ(p.describe().at(0), "a.colour = green  red|green  a colour");
  try {
    p.set("a.colour", "blue");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "test setting 'a.colour': 'blue' is not one of red|green");
  }
  EXPECT_EQ(cfg.colour, Colour::Green);  // unchanged by the rejected value
}

TEST(ParseOverride, SplitsAtTheFirstEquals) {
  EXPECT_EQ(parse_override("a=b=c"), std::make_pair(std::string("a"), std::string("b=c")));
  EXPECT_EQ(parse_override("a="), std::make_pair(std::string("a"), std::string("")));
  EXPECT_THROW(parse_override("novalue"), Error);
  EXPECT_THROW(parse_override("=1"), Error);
}

TEST(Text, ControlCharactersAreFoundAndWrittenOut) {
  EXPECT_FALSE(cdacn::has_control_character("acrobot-state 'q' \\ | #"));
  EXPECT_FALSE(cdacn::has_control_character("\xc3\xa9t\xc3\xa9"));  // UTF-8 is not control
  EXPECT_TRUE(cdacn::has_control_character(std::string("a\0b", 3)));
  for (char c : {'\n', '\r', '\t', '\x1b', '\x7f'})
    EXPECT_TRUE(cdacn::has_control_character(std::string("x") + c)) << int(c);
  EXPECT_EQ(cdacn::printable("a\nb\rc\td\x1b"
                             "e\x7f"),
            "a\\nb\\rc\\td\\x1be\\x7f");
  EXPECT_EQ(cdacn::printable("plain \\ 'text'"), "plain \\ 'text'");
}

TEST(Rng, SameSeedSameStreamDifferentSeedsDiffer) {
  Rng a(42), b(42), c(43);
  for (int i = 0; i < 100; ++i) {
    const auto x = a.next_u64();
    EXPECT_EQ(x, b.next_u64());
    EXPECT_NE(x, c.next_u64());
  }
}

TEST(Rng, KnownFirstOutputIsPlatformIndependent) {
  // splitmix64(0) seeds and xoshiro256** output, computed by hand from the reference
  // algorithms: a change of generator (or of seeding) changes every recorded experiment.
  Rng r(0);
  const Rng::State s = r.state();
  EXPECT_EQ(s[0], 0xe220a8397b1dcdafULL);
  EXPECT_EQ(s[1], 0x6e789e6aa1b965f4ULL);
  const std::uint64_t rotl7 = ((s[1] * 5) << 7) | ((s[1] * 5) >> 57);
  EXPECT_EQ(r.next_u64(), rotl7 * 9);
}

TEST(Rng, UniformAndBelowStayInRangeAndCoverIt) {
  Rng r(1);
  double lo = 1, hi = 0, sum = 0;
  std::set<std::uint64_t> seen;
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform(-2.0, 3.0);
    ASSERT_GE(u, -2.0);
    ASSERT_LT(u, 3.0);
    lo = std::min(lo, u);
    hi = std::max(hi, u);
    sum += u;
    const auto k = r.below(7);
    ASSERT_LT(k, 7u);
    seen.insert(k);
  }
  EXPECT_LT(lo, -1.99);
  EXPECT_GT(hi, 2.99);
  EXPECT_NEAR(sum / n, 0.5, 0.02);  // mean of U(-2, 3); 4 sigma is ~0.018
  EXPECT_EQ(seen.size(), 7u);
}

TEST(Rng, NormalHasUnitMoments) {
  Rng r(7);
  double s = 0, s2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = r.normal();
    ASSERT_TRUE(std::isfinite(x));
    s += x;
    s2 += x * x;
  }
  EXPECT_NEAR(s / n, 0.0, 0.01);
  EXPECT_NEAR(s2 / n, 1.0, 0.015);
}

TEST(Rng, StateRoundTrip) {
  Rng a(9);
  a.next_u64();
  Rng b(0);
  b.set_state(a.state());
  EXPECT_EQ(a.next_u64(), b.next_u64());
}

}  // namespace
}  // namespace cdacn
