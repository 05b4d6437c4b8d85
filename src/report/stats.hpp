#pragma once
// Statistics over seeds: mean, sample standard deviation and the 95% confidence interval of
// the mean from Student's t distribution (docs/report.md).
#include <cstddef>
#include <optional>
#include <span>

namespace cdacn::report {

// The p-quantile of Student's t distribution with `df` degrees of freedom (df > 0, any real),
// p in (0, 1). Computed by inverting the CDF (regularised incomplete beta function) to about
// 1e-12, so it is right for every df, not only tabulated ones: t(0.975, 1) = 12.7062,
// t(0.975, 2) = 4.3027, t(0.975, 4) = 2.7764, t(0.975, df -> inf) -> 1.95996.
double student_t_quantile(double p, double df);

// Student's t CDF P(T <= t) for `df` degrees of freedom.
double student_t_cdf(double t, double df);

inline constexpr double kConfidence = 0.95;

// The estimate of a mean from n samples. With n = 1 there is no spread, so `sd` and `ci`
// are empty (no band is drawn and the table says "no CI").
struct Estimate {
  int n = 0;
  double mean = 0;
  std::optional<double> sd;  // sample standard deviation (divisor n - 1)
  std::optional<double> ci;  // half-width of the 95% CI: t(0.975, n-1) sd / sqrt(n)
  double lower() const { return ci ? mean - *ci : mean; }
  double upper() const { return ci ? mean + *ci : mean; }
};

// Error for an empty sample or a non-finite value.
Estimate estimate(std::span<const double> samples);

// Area under a learning curve: the mean of its scores over its evaluation points (equal
// weight each; with the protocol's evenly spaced evaluations this is the area under the
// curve divided by its length in iterations). Error for an empty curve.
double area_under_curve(std::span<const double> scores);

// The mean of a curve's last k scores, a final score less at the mercy of one evaluation's
// start states (`cdacn report --last K`). Error for k = 0 or a curve shorter than k.
double mean_of_last(std::span<const double> scores, std::size_t k);

// The index of the first score >= threshold (how soon a run reaches a level: `cdacn report
// --threshold X`); nullopt if none does.
std::optional<std::size_t> first_reaching(std::span<const double> scores, double threshold);

}  // namespace cdacn::report
