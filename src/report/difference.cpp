#include "report/difference.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "core/error.hpp"
#include "report/stats.hpp"

namespace cdacn::report {

namespace {

struct Moments {
  double n = 0, mean = 0, var = 0;  // sample variance, divisor n - 1
};

Moments moments(std::span<const double> x, const char* side) {
  if (x.size() < 2)
    throw Error(std::string("a difference of means needs two or more runs on each side; ") + side +
                " has " + std::to_string(x.size()));
  Moments m;
  m.n = static_cast<double>(x.size());
  for (double v : x) {
    if (!std::isfinite(v)) throw Error("a difference of means of a non-finite score");
    m.mean += v;
  }
  m.mean /= m.n;
  for (double v : x) m.var += (v - m.mean) * (v - m.mean);
  m.var /= m.n - 1;
  return m;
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
  const Moments mx = moments(x, "the first"), my = moments(y, "the second");
  const double a = mx.var / mx.n, b = my.var / my.n;
  Difference d;
  d.mean = mx.mean - my.mean;
  d.df = welch_df(a, mx.n, b, my.n);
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
