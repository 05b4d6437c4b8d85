#include "report/summary.hpp"

#include <algorithm>
#include <iterator>

#include "core/error.hpp"

namespace cdacn::report {

namespace {

std::vector<std::int64_t> common_iterations(const VariantRuns& v) {
  std::vector<std::int64_t> common = v.runs.front().curve.iteration;
  for (const SeedRun& run : v.runs) {
    std::vector<std::int64_t> both;
    std::set_intersection(common.begin(), common.end(), run.curve.iteration.begin(),
                          run.curve.iteration.end(), std::back_inserter(both));
    common = std::move(both);
  }
  return common;
}

// The values of `column` at `iterations` (all present in the run: they are common ones).
std::vector<double> at(const Curve& c, const std::vector<double> Curve::*column,
                       const std::vector<std::int64_t>& iterations) {
  std::vector<double> out;
  out.reserve(iterations.size());
  std::size_t i = 0;
  for (std::int64_t it : iterations) {
    while (c.iteration[i] != it) ++i;
    out.push_back((c.*column)[i]);
  }
  return out;
}

}  // namespace

std::vector<double> VariantSummary::finals() const {
  std::vector<double> out;
  for (const auto& seed : per_seed) out.push_back(seed.final_score);
  return out;
}

VariantSummary summarize_variant(const VariantRuns& v, std::vector<std::string>& notes,
                                 const SummaryOptions& options) {
  const std::string label = v.group + "/" + v.name;
  VariantSummary s;
  s.group = v.group;
  s.name = v.name;
  s.variant = v.variant;
  s.iterations = common_iterations(v);
  if (s.iterations.empty())
    throw Error(label + ": its seeds have no evaluation (iteration) in common");

  bool differ = false;
  std::string ends;
  for (const SeedRun& run : v.runs) {
    s.seeds.push_back(run.seed);
    differ = differ || run.curve.iteration != s.iterations;
    ends +=
        (ends.empty() ? "" : ", ") + run.seed + " " + std::to_string(run.curve.iteration.back());
  }
  if (differ)
    notes.push_back(label + ": seeds differ (last iteration: " + ends + "); using the " +
                    std::to_string(s.iterations.size()) + " evaluations up to " +
                    std::to_string(s.iterations.back()) + " that all " +
                    std::to_string(v.runs.size()) + " have");

  const bool last_k = options.last && s.iterations.size() >= *options.last;
  if (options.last && !last_k)
    notes.push_back(label + ": " + std::to_string(s.iterations.size()) +
                    " evaluations in common, fewer than the last " + std::to_string(*options.last) +
                    " asked for; no mean of the last " + std::to_string(*options.last));
  std::vector<std::vector<double>> scores, qs;
  std::vector<double> finals, bests, aucs, saturated, lasts;
  for (const SeedRun& run : v.runs) {
    if (!run.curve.saturated_fraction.empty())
      saturated.push_back(at(run.curve, &Curve::saturated_fraction, s.iterations).back());
    scores.push_back(at(run.curve, &Curve::score, s.iterations));
    qs.push_back(at(run.curve, &Curve::avg_q, s.iterations));
    const std::vector<double>& r = scores.back();
    SeedScores seed;
    seed.seed = run.seed;
    seed.learner = run.learner;
    seed.final_score = r.back();
    // Best and AUC are over the trained evaluations: the iteration-0 row (the untrained policy,
    // docs/training.md) stands for no training interval. A curve of that row alone keeps it.
    const auto trained = r.begin() + (s.iterations.front() == 0 && r.size() > 1 ? 1 : 0);
    seed.best = *std::max_element(trained, r.end());
    seed.auc = area_under_curve({trained, r.end()});
    if (last_k) seed.last_mean = mean_of_last(r, *options.last);
    if (options.threshold)
      if (const auto i = first_reaching(r, *options.threshold))
        seed.first_reaching = s.iterations[*i];
    finals.push_back(seed.final_score);
    bests.push_back(seed.best);
    aucs.push_back(seed.auc);
    if (seed.last_mean) lasts.push_back(*seed.last_mean);
    s.per_seed.push_back(std::move(seed));
  }
  for (std::size_t k = 0; k < s.iterations.size(); ++k) {
    std::vector<double> r_k, q_k;
    for (std::size_t j = 0; j < v.runs.size(); ++j) {
      r_k.push_back(scores[j][k]);
      q_k.push_back(qs[j][k]);
    }
    s.score.push_back(estimate(r_k));
    s.q.push_back(estimate(q_k));
  }
  s.final_score = estimate(finals);
  s.best_score = estimate(bests);
  s.auc = estimate(aucs);
  if (last_k) s.last_mean = estimate(lasts);
  if (saturated.size() == v.runs.size()) s.final_saturated = estimate(saturated);
  return s;
}

std::vector<VariantSummary> summarize_grid(const Grid& grid, std::vector<std::string>& notes,
                                           const SummaryOptions& options) {
  std::vector<VariantSummary> out;
  for (const VariantRuns& v : grid.variants) out.push_back(summarize_variant(v, notes, options));
  return out;
}

}  // namespace cdacn::report
