#pragma once
// results.md's aggregate statistics (docs/report.md, "Aggregate statistics"): per thesis
// variant, the IQM of its seeds' final scores in each group and over all groups (min-max
// normalised within each group), and per rule the probability that consolidated networks beat
// separate ones, each with its 95% stratified-bootstrap interval (report/aggregate.hpp).
#include <cstdint>
#include <string>
#include <vector>

#include "report/metric.hpp"
#include "report/summary.hpp"

namespace cdacn::report {

inline constexpr std::uint64_t kBootstrapSeed = 0;

// The section's Markdown ("" when no thesis variant ran), its prose naming `metric` (the one
// the summaries' scores are of). Lines end in '\n'.
std::string aggregate_markdown(const std::vector<VariantSummary>& summaries,
                               const Metric& metric = kAvgReward,
                               std::uint64_t seed = kBootstrapSeed);

// The figure of the "all groups" columns (report/aggregate.png): IQM per variant and
// P(C-DACN > DACN) per rule, each point with its interval. `data` is its data file's text (one
// block per panel; "" when no thesis variant ran), `script` the gnuplot script drawing it.
inline constexpr const char* kAggregateStem = "aggregate";
struct AggregateFigure {
  std::string data, script;
};
AggregateFigure aggregate_figure(const std::vector<VariantSummary>& summaries,
                                 const Metric& metric = kAvgReward,
                                 std::uint64_t seed = kBootstrapSeed);
std::string aggregate_data_file();  // data/aggregate.dat, relative to the report folder

}  // namespace cdacn::report
