#include "report/aggregate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "core/error.hpp"
#include "core/rng.hpp"

namespace cdacn::report {

namespace {

void require_scores(std::span<const double> x, const char* what) {
  if (x.empty()) throw Error(std::string(what) + ": no score");
  for (double v : x)
    if (!std::isfinite(v)) throw Error(std::string(what) + ": a score is not finite");
}

// One bootstrap sample of each environment's runs: n draws with replacement from its n.
TaskScores resample(const TaskScores& scores, Rng& rng) {
  TaskScores out(scores.size());
  for (std::size_t k = 0; k < scores.size(); ++k) {
    const auto n = scores[k].size();
    out[k].reserve(n);
    for (std::size_t i = 0; i < n; ++i) out[k].push_back(scores[k][rng.below(n)]);
  }
  return out;
}

std::vector<double> flattened(const TaskScores& scores) {
  std::vector<double> all;
  for (const auto& task : scores) all.insert(all.end(), task.begin(), task.end());
  return all;
}

double mean_improvement(const TaskScores& x, const TaskScores& y) {
  double sum = 0;
  for (std::size_t k = 0; k < x.size(); ++k) sum += probability_of_improvement(x[k], y[k]);
  return sum / static_cast<double>(x.size());
}

template <class Statistic>
Interval bootstrap(Statistic statistic, double point, int reps, std::uint64_t seed) {
  if (reps < 1) throw Error("bootstrap: reps must be at least 1");
  Rng rng(seed);
  std::vector<double> draws;
  draws.reserve(static_cast<std::size_t>(reps));
  for (int r = 0; r < reps; ++r) draws.push_back(statistic(rng));
  return {point, percentile(draws, 2.5), percentile(draws, 97.5)};
}

}  // namespace

double interquartile_mean(std::span<const double> x) {
  require_scores(x, "interquartile mean");
  std::vector<double> sorted(x.begin(), x.end());
  std::sort(sorted.begin(), sorted.end());
  const std::size_t cut = sorted.size() / 4;
  const auto first = sorted.begin() + static_cast<std::ptrdiff_t>(cut);
  const auto last = sorted.end() - static_cast<std::ptrdiff_t>(cut);
  return std::accumulate(first, last, 0.0) / static_cast<double>(last - first);
}

double percentile(std::vector<double> x, double q) {
  if (x.empty()) throw Error("percentile: no value");
  if (!(q >= 0 && q <= 100)) throw Error("percentile: q must be in [0, 100]");
  std::sort(x.begin(), x.end());
  const double pos = q / 100.0 * static_cast<double>(x.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, x.size() - 1);
  return x[lo] + (pos - static_cast<double>(lo)) * (x[hi] - x[lo]);
}

double probability_of_improvement(std::span<const double> x, std::span<const double> y) {
  require_scores(x, "probability of improvement");
  require_scores(y, "probability of improvement");
  double wins = 0;
  for (double a : x)
    for (double b : y) wins += a > b ? 1.0 : a == b ? 0.5 : 0.0;
  return wins / (static_cast<double>(x.size()) * static_cast<double>(y.size()));
}

Interval iqm_interval(const TaskScores& scores, std::uint64_t seed, int reps) {
  if (scores.empty()) throw Error("interquartile mean: no environment");
  for (const auto& task : scores) require_scores(task, "interquartile mean");
  const double point = interquartile_mean(flattened(scores));
  return bootstrap([&](Rng& rng) { return interquartile_mean(flattened(resample(scores, rng))); },
                   point, reps, seed);
}

Interval improvement_interval(const TaskScores& x, const TaskScores& y, std::uint64_t seed,
                              int reps) {
  if (x.empty() || x.size() != y.size())
    throw Error("probability of improvement: both sides need runs on the same environments");
  const double point = mean_improvement(x, y);
  return bootstrap(
      [&](Rng& rng) {
        const TaskScores rx = resample(x, rng);
        return mean_improvement(rx, resample(y, rng));
      },
      point, reps, seed);
}

std::vector<std::vector<double>> min_max_normalized(
    const std::vector<std::vector<double>>& per_algorithm) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& runs : per_algorithm)
    for (double v : runs) {
      if (!std::isfinite(v)) throw Error("normalisation: a score is not finite");
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  std::vector<std::vector<double>> out = per_algorithm;
  for (auto& runs : out)
    for (double& v : runs) v = hi > lo ? (v - lo) / (hi - lo) : 0.0;
  return out;
}

}  // namespace cdacn::report
