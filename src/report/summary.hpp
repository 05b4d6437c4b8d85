#pragma once
// One variant's seeds combined: the learning curves' mean and 95% CI at every evaluation all
// seeds have, and the per-seed scores (final, best, area under the curve; on request the mean
// of the last K evaluations and the first evaluation at a threshold) as estimates over seeds
// (docs/report.md). The scores are of the report's metric (report/metric.hpp).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "report/grid.hpp"
#include "report/stats.hpp"

namespace cdacn::report {

// What the report computes beyond final, best and AUC (`cdacn report --last K --threshold X`).
struct SummaryOptions {
  std::optional<std::size_t> last;  // K >= 1: the mean of each seed's last K evaluations
  std::optional<double> threshold;  // the first evaluation with a score >= X, per seed
};

// One seed's scores, over the variant's common evaluations.
struct SeedScores {
  std::string seed;
  std::string learner;  // SeedRun::learner: "fused", "libtorch" or "" (not recorded)
  double final_score = 0, best = 0, auc = 0;
  std::optional<double> last_mean;  // with SummaryOptions::last, if the curve has K evaluations
  // With SummaryOptions::threshold: the iteration of the first evaluation at or above it
  // (iteration 0, the untrained policy, included); nullopt if none is.
  std::optional<std::int64_t> first_reaching;
};

struct VariantSummary {
  std::string group, name;
  std::optional<agent::Variant> variant;  // as in VariantRuns
  std::vector<std::string> seeds;         // the seed directories used
  std::vector<std::int64_t> iterations;   // evaluations every seed has, increasing
  std::vector<Estimate> score, q;         // per iteration, over seeds
  Estimate final_score;                   // the score at the last common evaluation
  Estimate best_score;                    // max of the score over the common evaluations
  Estimate auc;                           // area_under_curve over the common evaluations
  std::vector<SeedScores> per_seed;       // in seed order
  // The mean over seeds of SeedScores::last_mean, when every seed has one.
  std::optional<Estimate> last_mean;
  // saturated_fraction at the last common evaluation; only when every seed logged it.
  std::optional<Estimate> final_saturated;
  int seeds_used() const { return static_cast<int>(seeds.size()); }
  // Each seed's score at the last common evaluation (per_seed's final_score), in seed order.
  std::vector<double> finals() const;
};

// Uses the evaluations (iterations) that all of the variant's seeds have, so an unfinished
// seed shortens the variant's curve; a note says so when seeds differ, and when they are fewer
// than SummaryOptions::last (no mean of the last K then). Error if the seeds share no
// evaluation.
VariantSummary summarize_variant(const VariantRuns& v, std::vector<std::string>& notes,
                                 const SummaryOptions& options = {});

std::vector<VariantSummary> summarize_grid(const Grid& grid, std::vector<std::string>& notes,
                                           const SummaryOptions& options = {});

}  // namespace cdacn::report
