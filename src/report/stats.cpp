#include "report/stats.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "core/error.hpp"

namespace cdacn::report {

namespace {

// Continued fraction of the incomplete beta function, evaluated by the modified Lentz method
// (Press et al., Numerical Recipes, 3rd ed., section 6.4). Converges fast for x < (a+1)/(a+b+2).
double beta_continued_fraction(double a, double b, double x) {
  constexpr double kTiny = 1e-300;
  constexpr double kEps = 1e-15;
  const double qab = a + b, qap = a + 1.0, qam = a - 1.0;
  double c = 1.0;
  double d = 1.0 - qab * x / qap;
  if (std::fabs(d) < kTiny) d = kTiny;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= 10000; ++m) {
    const double m2 = 2.0 * m;
    double aa = m * (b - m) * x / ((qam + m2) * (a + m2));
    d = 1.0 + aa * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    h *= d * c;
    aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
    d = 1.0 + aa * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::fabs(del - 1.0) < kEps) break;
  }
  return h;
}

// Regularised incomplete beta function I_x(a, b), x in [0, 1].
double incomplete_beta(double a, double b, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  const double log_front =
      std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x);
  const double front = std::exp(log_front);
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_continued_fraction(a, b, x) / a;
  return 1.0 - front * beta_continued_fraction(b, a, 1.0 - x) / b;
}

// P(T > t) for t >= 0, computed directly (not as 1 - CDF) so that small tails stay accurate.
double upper_tail(double t, double df) {
  return 0.5 * incomplete_beta(0.5 * df, 0.5, df / (df + t * t));
}

}  // namespace

double student_t_cdf(double t, double df) {
  if (!(df > 0) || !std::isfinite(df))
    throw Error("Student's t: degrees of freedom must be positive and finite, not " +
                std::to_string(df));
  if (std::isnan(t)) throw Error("Student's t: the argument is NaN");
  return t >= 0 ? 1.0 - upper_tail(t, df) : upper_tail(-t, df);
}

double student_t_quantile(double p, double df) {
  if (!(df > 0) || !std::isfinite(df))
    throw Error("Student's t: degrees of freedom must be positive and finite, not " +
                std::to_string(df));
  if (!(p > 0 && p < 1))
    throw Error("Student's t: the probability must be in (0, 1), not " + std::to_string(p));
  if (p == 0.5) return 0.0;
  if (p < 0.5) return -student_t_quantile(1.0 - p, df);
  // Solve upper_tail(t) = 1 - p by bisection: upper_tail falls monotonically from 1/2 at 0.
  const double tail = 1.0 - p;
  double lo = 0.0, hi = 1.0;
  while (upper_tail(hi, df) > tail) {
    lo = hi;
    hi *= 2.0;
    if (!std::isfinite(hi)) throw Error("Student's t: quantile out of range");
  }
  for (int i = 0; i < 200 && hi - lo > 1e-13 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (upper_tail(mid, df) > tail ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

Estimate estimate(std::span<const double> samples) {
  if (samples.empty()) throw Error("cannot estimate a mean from no samples");
  double sum = 0;
  for (double v : samples) {
    if (!std::isfinite(v)) throw Error("cannot estimate a mean from a non-finite value");
    sum += v;
  }
  Estimate e;
  e.n = static_cast<int>(samples.size());
  e.mean = sum / e.n;
  if (e.n < 2) return e;
  double squares = 0;
  for (double v : samples) squares += (v - e.mean) * (v - e.mean);
  e.sd = std::sqrt(squares / (e.n - 1));
  const double t = student_t_quantile(0.5 + 0.5 * kConfidence, e.n - 1);
  e.ci = t * *e.sd / std::sqrt(static_cast<double>(e.n));
  return e;
}

double area_under_curve(std::span<const double> scores) {
  if (scores.empty()) throw Error("area under the curve of an empty curve");
  double sum = 0;
  for (double v : scores) sum += v;
  return sum / static_cast<double>(scores.size());
}

double mean_of_last(std::span<const double> scores, std::size_t k) {
  if (k == 0) throw Error("the mean of the last 0 evaluations is undefined (k must be >= 1)");
  if (scores.size() < k)
    throw Error("the mean of the last " + std::to_string(k) + " evaluations of a curve of " +
                std::to_string(scores.size()));
  return area_under_curve(scores.last(k));
}

std::optional<std::size_t> first_reaching(std::span<const double> scores, double threshold) {
  for (std::size_t i = 0; i < scores.size(); ++i)
    if (scores[i] >= threshold) return i;
  return std::nullopt;
}

}  // namespace cdacn::report
