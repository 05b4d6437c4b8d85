#include "train/metrics_columns.hpp"

#include <array>
#include <sstream>

namespace cdacn::train {

namespace {

// Declarative table: file order is row order; the last value is the layout that added it.
constexpr MetricsLayout k11 = MetricsLayout::WithoutActions;
constexpr MetricsLayout kActions = MetricsLayout::WithActions;
constexpr MetricsLayout kBetter = MetricsLayout::WithBetterSamples;
constexpr std::array<MetricsColumn, 14> kColumns{{
    {metrics_column::iteration, "the iteration of the evaluation (0 is the untrained policy)",
     [](const MetricsRow& r) -> LogValue { return r.iteration; }, k11},
    {metrics_column::avg_reward, "reward per step over the evaluation's greedy steps",
     [](const MetricsRow& r) -> LogValue { return r.eval.avg_reward; }, k11},
    {metrics_column::avg_q, "Q(s, pi(s)) averaged over the evaluation's states",
     [](const MetricsRow& r) -> LogValue { return r.eval.avg_q; }, k11},
    {"eval_return", "mean return of the evaluation episodes that ended (nan if none did)",
     [](const MetricsRow& r) -> LogValue { return r.eval.avg_return; }, k11},
    {"epsilon", "the exploration probability at this iteration",
     [](const MetricsRow& r) -> LogValue { return r.epsilon; }, k11},
    {"episodes", "training episodes finished so far",
     [](const MetricsRow& r) -> LogValue { return r.episodes; }, k11},
    {"train_return", "mean return of the training episodes since the previous row (nan if none)",
     [](const MetricsRow& r) -> LogValue { return r.train_return; }, k11},
    {"critic_loss", "mean critic loss since the previous row",
     [](const MetricsRow& r) -> LogValue { return r.critic_loss; }, k11},
    {"actor_loss", "mean actor loss since the previous row (over the actor's updates)",
     [](const MetricsRow& r) -> LogValue { return r.actor_loss; }, k11},
    {"active_fraction", "mean share of samples whose deltaA is non-zero since the previous row",
     [](const MetricsRow& r) -> LogValue { return r.active_fraction; }, k11},
    {"updates", "learner updates so far", [](const MetricsRow& r) -> LogValue { return r.updates; },
     k11},
    {"mean_abs_action", "mean |a| over every component of the evaluation's greedy actions",
     [](const MetricsRow& r) -> LogValue { return r.eval.mean_abs_action; }, kActions},
    {metrics_column::saturated_fraction, "share of greedy action components with |a| >= 0.99",
     [](const MetricsRow& r) -> LogValue { return r.eval.saturated_fraction; }, kActions},
    {"better_sample_fraction",
     "mean share of samples with Q(s, a) > Q(s, pi(s)) since the previous row (nan for TD)",
     [](const MetricsRow& r) -> LogValue { return r.better_sample_fraction; }, kBetter},
}};

bool in_layout(const MetricsColumn& c, MetricsLayout layout) {
  return static_cast<int>(c.since) <= static_cast<int>(layout);
}

}  // namespace

std::span<const MetricsColumn> metrics_columns() { return kColumns; }

std::string format_log_number(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

std::string metrics_header(MetricsLayout layout) {
  std::string line;
  for (const MetricsColumn& c : kColumns) {
    if (!in_layout(c, layout)) continue;
    if (!line.empty()) line += ',';
    line += c.name;
  }
  return line;
}

std::optional<MetricsLayout> metrics_layout_of(std::string_view header) {
  for (int l = 0; l <= static_cast<int>(MetricsLayout::Current); ++l)
    if (header == metrics_header(static_cast<MetricsLayout>(l)))
      return static_cast<MetricsLayout>(l);
  return std::nullopt;
}

std::string metrics_row_text(const MetricsRow& row, MetricsLayout layout) {
  std::string line;
  bool first = true;
  for (const MetricsColumn& c : kColumns) {
    if (!in_layout(c, layout)) continue;
    if (!first) line += ',';
    first = false;
    const LogValue v = c.value(row);
    if (const auto* n = std::get_if<std::int64_t>(&v))
      line += std::to_string(*n);
    else
      line += format_log_number(std::get<double>(v));
  }
  line += '\n';
  return line;
}

}  // namespace cdacn::train
