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

// The figure of the "all groups" columns (report/aggregate.png): IQM per variant and
// P(C-DACN > DACN) per rule, each point with its interval. Its data file (relative to the
// report folder) holds one block per panel; the text is "" when no thesis variant ran.
inline constexpr const char* kAggregateStem = "aggregate";
std::string aggregate_data_text(const std::vector<VariantSummary>& summaries,
                                std::uint64_t seed = kBootstrapSeed);
std::string aggregate_data_file();  // data/aggregate.dat
// The gnuplot script drawing it; `with_improvement`: the data has the second block.
std::string aggregate_gnuplot_script(bool with_improvement);
bool has_improvement_rows(const std::vector<VariantSummary>& summaries);

}  // namespace cdacn::report
