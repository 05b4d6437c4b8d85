#pragma once
// results.md's aggregate statistics (docs/report.md, "Aggregate statistics"): per thesis
// variant, the IQM of its seeds' final scores in each group and over all groups (min-max
// normalised within each group), and per rule the probability that consolidated networks beat
// separate ones, each with its 95% stratified-bootstrap interval (report/aggregate.hpp).
#include <cstdint>
#include <string>
#include <vector>

#include "report/summary.hpp"

namespace cdacn::report {

inline constexpr std::uint64_t kBootstrapSeed = 0;

// The section's Markdown ("" when no thesis variant ran). Lines end in '\n'.
std::string aggregate_markdown(const std::vector<VariantSummary>& summaries,
                               std::uint64_t seed = kBootstrapSeed);

}  // namespace cdacn::report
