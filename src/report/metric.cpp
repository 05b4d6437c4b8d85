#include "report/metric.hpp"

#include "core/error.hpp"
#include "core/text.hpp"

namespace cdacn::report {

const Metric& metric_named(std::string_view column) {
  for (const Metric* m : {&kAvgReward, &kEvalReturn})
    if (m->column == column) return *m;
  throw Error("unknown metric '" + printable(std::string(column)) + "' (choose " +
              std::string(kAvgReward.column) + " or " + std::string(kEvalReturn.column) + ")");
}

}  // namespace cdacn::report
