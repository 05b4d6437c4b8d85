#pragma once
// Aggregate statistics over runs and environments, as current RL papers report them (Agarwal
// et al., "Deep Reinforcement Learning at the Edge of the Statistical Precipice", NeurIPS 2021,
// and its library rliable; docs/report.md, "Aggregate statistics"): the interquartile mean of
// scores, the probability of improvement of one algorithm over another, and their 95%
// confidence intervals by the stratified bootstrap (runs resampled with replacement within
// each environment). Seeded: the same scores and seed give the same intervals.
#include <cstdint>
#include <span>
#include <vector>

namespace cdacn::report {

// Scores of one algorithm: one vector per environment (task), one score per run (seed).
using TaskScores = std::vector<std::vector<double>>;

struct Interval {
  double point = 0;             // the statistic on the scores themselves
  double lower = 0, upper = 0;  // the 2.5% and 97.5% percentiles of its bootstrap distribution
};

inline constexpr int kBootstrapReps = 2000;

// scipy.stats.trim_mean(x, 0.25), rliable's IQM: the mean of the sorted scores after
// floor(n / 4) are cut from each end (n < 4 cuts none). Error for no score or a non-finite one.
double interquartile_mean(std::span<const double> x);

// The q-th percentile (q in [0, 100]) with linear interpolation between order statistics
// (numpy's default): position q/100 * (n - 1). Error for no value.
double percentile(std::vector<double> x, double q);

// P(X > Y) for one environment: the share of pairs (x_i, y_j) with x_i > y_j, ties counting one
// half (the Mann-Whitney U statistic over n m). Error for an empty side.
double probability_of_improvement(std::span<const double> x, std::span<const double> y);

// IQM of every run of every environment together (scores already on one scale), with its
// stratified-bootstrap interval. Error for an environment without runs.
Interval iqm_interval(const TaskScores& scores, std::uint64_t seed, int reps = kBootstrapReps);

// P(X > Y) averaged over the environments (x[k] and y[k] are environment k's runs of each),
// with its stratified-bootstrap interval (each side's runs resampled within each environment).
// Error when the two do not cover the same number of environments.
Interval improvement_interval(const TaskScores& x, const TaskScores& y, std::uint64_t seed,
                              int reps = kBootstrapReps);

// Scores of several algorithms on one environment mapped to [0, 1] by the lowest and highest
// score any of them reached there (all equal: all 0), so environments of different reward
// scales can be aggregated. `per_algorithm[a]` holds algorithm a's runs.
std::vector<std::vector<double>> min_max_normalized(
    const std::vector<std::vector<double>>& per_algorithm);

}  // namespace cdacn::report
