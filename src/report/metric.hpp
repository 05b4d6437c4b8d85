#pragma once
// Which metrics.csv column a report measures (`cdacn report --metric`; docs/report.md,
// "Which score"). Every table, figure and aggregate statistic of one report uses the same one.
#include <string>
#include <string_view>

namespace cdacn::report {

struct Metric {
  std::string_view column;      // metrics.csv's column: "avg_reward"
  std::string_view name;        // in prose: "average reward per step"
  std::string_view short_name;  // in table headers: "avg reward/step"
  std::string_view data_id;     // the data files' column prefix: "reward" (reward_mean, ...)
  // Why a NaN in the column is possible, for the error that names it ("" if it never is).
  std::string_view nan_reason;
};

// The thesis's measure (section VIII): mean reward per step over the evaluation's greedy steps.
inline constexpr Metric kAvgReward{"avg_reward", "average reward per step", "avg reward/step",
                                   "reward", ""};
// The mean return of the evaluation's whole episodes (what RL Zoo and most papers report for
// Pendulum-v1); NaN in a run where no evaluation episode ended.
inline constexpr Metric kEvalReturn{
    "eval_return", "evaluation return", "eval return", "return",
    "eval_return is nan when no evaluation episode ended (report such runs with --metric "
    "avg_reward)"};

// The metric named by its column; Error "unknown metric 'X' (choose avg_reward or eval_return)".
const Metric& metric_named(std::string_view column);

}  // namespace cdacn::report
