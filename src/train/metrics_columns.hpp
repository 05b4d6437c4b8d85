#pragma once
// metrics.csv's columns, declared once (docs/training.md, "Output directory"; docs/design.md,
// "How to add a logged quantity"). The table drives the CSV header and the row writer (RunLog),
// the layouts older runs keep when resumed, the dict the Python module hands to a
// training callback, and the names `cdacn report` and `cdacn grid status` read. A new logged
// quantity is one row here plus its computation (a MetricsRow field the trainer fills).
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>

#include "train/metrics_row.hpp"

namespace cdacn::train {

// A cell: counts are printed as integers, everything else as format_log_number prints it.
using LogValue = std::variant<std::int64_t, double>;

// The layouts metrics.csv has had, oldest first: each adds columns at the end, and a resumed
// run goes on writing the layout its file has, so its file stays one table. A new column gets
// a new value here (Current moves to it) and that value as its `since`.
enum class MetricsLayout : int {
  WithoutActions = 0,     // the 11 columns runs wrote before mean_abs_action, saturated_fraction
  WithActions = 1,        // + mean_abs_action, saturated_fraction
  WithBetterSamples = 2,  // + better_sample_fraction
  Current = WithBetterSamples,
};

struct MetricsColumn {
  std::string_view name;
  std::string_view meaning;  // one line, as docs/training.md describes the column
  LogValue (*value)(const MetricsRow&);
  MetricsLayout since;  // the first layout that has it
};

// The names other parts read by name (the report, grid status); each is a row of the table.
namespace metrics_column {
inline constexpr std::string_view iteration = "iteration";
inline constexpr std::string_view avg_reward = "avg_reward";
inline constexpr std::string_view avg_q = "avg_q";
inline constexpr std::string_view saturated_fraction = "saturated_fraction";
}  // namespace metrics_column

// Every column in file order.
std::span<const MetricsColumn> metrics_columns();

// The header line of a layout, without its newline.
std::string metrics_header(MetricsLayout layout);
// The layout a header line names (without its newline); nullopt if it is neither.
std::optional<MetricsLayout> metrics_layout_of(std::string_view header);
// One row in a layout, with its newline.
std::string metrics_row_text(const MetricsRow& row, MetricsLayout layout);

// The number as the logs print it (10 significant digits; "nan" for NaN).
std::string format_log_number(double v);

}  // namespace cdacn::train
