#pragma once
// Is consolidated better than separate? The difference of two variants' mean final scores with
// Welch's 95% interval, and, where the interval holds 0, how many seeds per variant would
// separate it if the true difference and spreads were the ones observed (docs/report.md,
// "Consolidated minus separate"). issue 30 asks to claim a difference only where intervals
// separate and otherwise to say how many seeds would.
#include <optional>
#include <span>

namespace cdacn::report {

struct Difference {
  double mean = 0;              // mean(x) - mean(y)
  double lower = 0, upper = 0;  // Welch's 95% interval
  double df = 0;                // Welch-Satterthwaite degrees of freedom (infinite: no spread)
  bool separated() const { return lower > 0 || upper < 0; }
};

// Welch's two-sample t interval for mean(x) - mean(y), unequal variances. Error with fewer than
// two runs on a side or a non-finite score. Both sides without spread: the interval is the point.
Difference welch_difference(std::span<const double> x, std::span<const double> y);

// The smallest number of seeds n (>= 2) per variant for which Welch's 95% interval of a
// difference `mean_difference` between samples of standard deviations `sd_x` and `sd_y` would
// exclude 0: t(0.975, df(n)) * sqrt((sd_x^2 + sd_y^2) / n) < |mean_difference|, df(n) Welch's for
// n a side. Empty when the difference is 0 or more than `cap` seeds would be needed. Error for a
// negative or non-finite argument, or cap < 2.
inline constexpr int kSeedCap = 1000;
std::optional<int> seeds_to_separate(double mean_difference, double sd_x, double sd_y,
                                     int cap = kSeedCap);

}  // namespace cdacn::report
