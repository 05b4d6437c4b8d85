#include "report/difference.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "core/error.hpp"
#include "report/stats.hpp"

namespace cdacn::report {

namespace {

// Mean and variance of one side from report::estimate (which refuses non-finite scores).
Estimate side(std::span<const double> x, const char* name) {
  if (x.size() < 2)
    throw Error(std::string("a difference of means needs two or more runs on each side; ") + name +
                " has " + std::to_string(x.size()));
  return estimate(x);
}

// Welch-Satterthwaite: (a + b)^2 / (a^2 / (nx - 1) + b^2 / (ny - 1)), a = vx / nx, b = vy / ny.
double welch_df(double a, double nx, double b, double ny) {
  const double denominator = a * a / (nx - 1) + b * b / (ny - 1);
  if (denominator == 0) return std::numeric_limits<double>::infinity();
  return (a + b) * (a + b) / denominator;
}

double t975(double df) {
  return std::isfinite(df) ? student_t_quantile(0.5 + 0.5 * kConfidence, df) : 1.959963984540054;
}

}  // namespace

Difference welch_difference(std::span<const double> x, std::span<const double> y) {
  const Estimate ex = side(x, "the first"), ey = side(y, "the second");
  const double nx = ex.n, ny = ey.n;
  const double a = *ex.sd * *ex.sd / nx, b = *ey.sd * *ey.sd / ny;
  Difference d;
  d.mean = ex.mean - ey.mean;
  d.df = welch_df(a, nx, b, ny);
  const double half = a + b == 0 ? 0.0 : t975(d.df) * std::sqrt(a + b);
  d.lower = d.mean - half;
  d.upper = d.mean + half;
  return d;
}

std::optional<int> seeds_to_separate(double mean_difference, double sd_x, double sd_y, int cap) {
  if (!std::isfinite(mean_difference) || !std::isfinite(sd_x) || !std::isfinite(sd_y) || sd_x < 0 ||
      sd_y < 0)
    throw Error("seeds to separate: the difference must be finite and the spreads finite and >= 0");
  if (cap < 2) throw Error("seeds to separate: the cap must be 2 or more seeds");
  const double d = std::abs(mean_difference);
  if (d == 0) return std::nullopt;
  const double vx = sd_x * sd_x, vy = sd_y * sd_y;
  for (int n = 2; n <= cap; ++n) {
    const double a = vx / n, b = vy / n;
    if (a + b == 0 || t975(welch_df(a, n, b, n)) * std::sqrt(a + b) < d) return n;
  }
  return std::nullopt;
}

}  // namespace cdacn::report
