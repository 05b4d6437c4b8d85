#pragma once
// One variant's seeds combined: the learning curves' mean and 95% CI at every evaluation all
// seeds have, and the per-seed scores (final, best, area under the curve) as estimates over
// seeds (docs/report.md).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "report/grid.hpp"
#include "report/stats.hpp"

namespace cdacn::report {

struct VariantSummary {
  std::string group, name;
  std::optional<agent::Variant> variant;  // as in VariantRuns
  std::vector<std::string> seeds;         // the seed directories used
  std::vector<std::int64_t> iterations;   // evaluations every seed has, increasing
  std::vector<Estimate> reward, q;        // per iteration, over seeds
  std::vector<double> finals;             // each seed's avg_reward there, in seed order
  Estimate final_reward;                  // avg_reward at the last common evaluation
  Estimate best_reward;                   // max of avg_reward over the common evaluations
  Estimate auc;                           // area_under_curve over the common evaluations
  // saturated_fraction at the last common evaluation; only when every seed logged it.
  std::optional<Estimate> final_saturated;
  int seeds_used() const { return static_cast<int>(seeds.size()); }
};

// Uses the evaluations (iterations) that all of the variant's seeds have, so an unfinished
// seed shortens the variant's curve; a note says so when seeds differ. Error if the seeds
// share no evaluation.
VariantSummary summarize_variant(const VariantRuns& v, std::vector<std::string>& notes);

std::vector<VariantSummary> summarize_grid(const Grid& grid, std::vector<std::string>& notes);

}  // namespace cdacn::report
