// report/difference.hpp: Welch's interval of a difference of means and the seeds that would
// separate it, against values worked out by hand from Student's t table.
#include "report/difference.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "core/error.hpp"

namespace cdacn::report {
namespace {

TEST(WelchDifference, EqualSpreads) {
  // Means 2 and 5, variances 1: a = b = 1/3, df = (2/3)^2 / (2 (1/3)^2 / 2) = 4,
  // half-width t(0.975, 4) sqrt(2/3) = 2.776445 * 0.816497 = 2.266958.
  const std::vector<double> x{1, 2, 3}, y{4, 5, 6};
  const Difference d = welch_difference(x, y);
  EXPECT_DOUBLE_EQ(d.mean, -3.0);
  EXPECT_NEAR(d.df, 4.0, 1e-12);
  EXPECT_NEAR(d.lower, -3.0 - 2.266958, 1e-6);
  EXPECT_NEAR(d.upper, -3.0 + 2.266958, 1e-6);
  EXPECT_TRUE(d.separated());
}

TEST(WelchDifference, UnequalSpreadsTakeWelchsDegreesOfFreedom) {
  // x: mean 1, variance 2 over 2 runs (a = 1); y: no spread (b = 0). df = 1^2 / (1^2 / 1) = 1,
  // half-width t(0.975, 1) * 1 = 12.706205: the interval holds 0.
  const std::vector<double> x{0, 2}, y{0, 0, 0};
  const Difference d = welch_difference(x, y);
  EXPECT_DOUBLE_EQ(d.mean, 1.0);
  EXPECT_NEAR(d.df, 1.0, 1e-12);
  EXPECT_NEAR(d.lower, 1.0 - 12.706205, 1e-5);
  EXPECT_NEAR(d.upper, 1.0 + 12.706205, 1e-5);
  EXPECT_FALSE(d.separated());
}

TEST(WelchDifference, NoSpreadIsThePoint) {
  const std::vector<double> x{1, 1}, y{0, 0};
  const Difference d = welch_difference(x, y);
  EXPECT_EQ(d.lower, 1.0);
  EXPECT_EQ(d.upper, 1.0);
  EXPECT_TRUE(std::isinf(d.df));
  EXPECT_TRUE(d.separated());
  const Difference same = welch_difference(x, x);
  EXPECT_EQ(same.mean, 0.0);
  EXPECT_FALSE(same.separated());
}

TEST(WelchDifference, RefusesOneRunOrANonFiniteScore) {
  const std::vector<double> one{1}, two{1, 2}, bad{1, std::nan("")};
  EXPECT_THROW(welch_difference(one, two), Error);
  EXPECT_THROW(welch_difference(two, one), Error);
  EXPECT_THROW(welch_difference(bad, two), Error);
  try {
    welch_difference(two, one);
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("the second has 1"), std::string::npos) << e.what();
  }
}

TEST(SeedsToSeparate, SmallestSeedCountWhoseIntervalExcludesZero) {
  // d = 3, sd 1 and 1: n = 2 gives df 2, 4.302653 * 1 > 3; n = 3 gives df 4, 2.266958 < 3.
  EXPECT_EQ(seeds_to_separate(3, 1, 1), 3);
  EXPECT_EQ(seeds_to_separate(-3, 1, 1), 3);  // the sign does not matter
  // d = 1: n = 8 gives df 14, 2.144787 * 0.5 = 1.0724 > 1; n = 9 gives df 16,
  // 2.119905 * sqrt(2/9) = 0.99934 < 1.
  EXPECT_EQ(seeds_to_separate(1, 1, 1), 9);
  // No spread: two seeds already separate any difference.
  EXPECT_EQ(seeds_to_separate(0.001, 0, 0), 2);
}

TEST(SeedsToSeparate, EmptyForNoDifferenceOrBeyondTheCap) {
  EXPECT_EQ(seeds_to_separate(0, 1, 1), std::nullopt);
  EXPECT_EQ(seeds_to_separate(0, 0, 0), std::nullopt);
  EXPECT_EQ(seeds_to_separate(1e-3, 1, 1), std::nullopt);  // about 8 million seeds
  EXPECT_EQ(seeds_to_separate(1, 1, 1, 8), std::nullopt);  // 9 needed
  EXPECT_EQ(seeds_to_separate(1, 1, 1, 9), 9);
}

TEST(SeedsToSeparate, RefusesBadArguments) {
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_THROW(seeds_to_separate(std::nan(""), 1, 1), Error);
  EXPECT_THROW(seeds_to_separate(inf, 1, 1), Error);
  EXPECT_THROW(seeds_to_separate(1, -1, 1), Error);
  EXPECT_THROW(seeds_to_separate(1, 1, inf), Error);
  EXPECT_THROW(seeds_to_separate(1, 1, 1, 1), Error);
}

}  // namespace
}  // namespace cdacn::report
