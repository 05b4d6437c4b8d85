// metrics.csv's column table (train/metrics_columns.hpp): the header and row text of every
// layout, written out here by hand so a reordered, renamed or dropped column fails; the layout
// a header names; and the table held to what reads it (docs/training.md's column list).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <set>
#include <string>

#include "test_util.hpp"
#include "train/metrics_columns.hpp"

namespace cdacn::train {
namespace {

constexpr const char* kCurrent =
    "iteration,avg_reward,avg_q,eval_return,epsilon,episodes,train_return,critic_loss,"
    "actor_loss,active_fraction,updates,mean_abs_action,saturated_fraction,"
    "better_sample_fraction";
constexpr const char* kWithActions =
    "iteration,avg_reward,avg_q,eval_return,epsilon,episodes,train_return,critic_loss,"
    "actor_loss,active_fraction,updates,mean_abs_action,saturated_fraction";
constexpr const char* kWithoutActions =
    "iteration,avg_reward,avg_q,eval_return,epsilon,episodes,train_return,critic_loss,"
    "actor_loss,active_fraction,updates";

MetricsRow distinct_row() {
  MetricsRow r;
  r.iteration = 123456789012;  // beyond 32 bits: printed whole, as an integer
  r.eval.avg_reward = -0.5;
  r.eval.avg_q = 1.0 / 3.0;  // 10 significant digits
  r.eval.avg_return = std::numeric_limits<double>::quiet_NaN();
  r.eval.episodes = 99;  // not a metrics column (the evaluation's own count)
  r.eval.mean_abs_action = 0.25;
  r.eval.saturated_fraction = 1;
  r.epsilon = 0.1;
  r.episodes = 7;
  r.train_return = -12.75;
  r.critic_loss = 2e-7;
  r.actor_loss = 3;
  r.active_fraction = 0.125;
  r.better_sample_fraction = 0.75;
  r.updates = 42;
  r.wall_seconds = 5;  // timing.csv's, not metrics.csv's
  return r;
}

TEST(MetricsColumns, HeadersOfEveryLayout) {
  EXPECT_EQ(metrics_header(MetricsLayout::Current), kCurrent);
  EXPECT_EQ(metrics_header(MetricsLayout::WithBetterSamples), kCurrent);
  EXPECT_EQ(metrics_header(MetricsLayout::WithActions), kWithActions);
  EXPECT_EQ(metrics_header(MetricsLayout::WithoutActions), kWithoutActions);
}

TEST(MetricsColumns, RowTextFollowsTheHeader) {
  EXPECT_EQ(metrics_row_text(distinct_row(), MetricsLayout::Current),
            "123456789012,-0.5,0.3333333333,nan,0.1,7,-12.75,2e-07,3,0.125,42,0.25,1,0.75\n");
  EXPECT_EQ(metrics_row_text(distinct_row(), MetricsLayout::WithActions),
            "123456789012,-0.5,0.3333333333,nan,0.1,7,-12.75,2e-07,3,0.125,42,0.25,1\n");
  EXPECT_EQ(metrics_row_text(distinct_row(), MetricsLayout::WithoutActions),
            "123456789012,-0.5,0.3333333333,nan,0.1,7,-12.75,2e-07,3,0.125,42\n");
  EXPECT_EQ(metrics_row_text(MetricsRow{}, MetricsLayout::Current),
            "0,0,0,0,0,0,0,0,0,0,0,0,0,0\n");
}

TEST(MetricsColumns, LayoutOfAHeader) {
  EXPECT_EQ(metrics_layout_of(kCurrent), MetricsLayout::Current);
  EXPECT_EQ(metrics_layout_of(kWithActions), MetricsLayout::WithActions);
  EXPECT_EQ(metrics_layout_of(kWithoutActions), MetricsLayout::WithoutActions);
  EXPECT_EQ(metrics_layout_of(""), std::nullopt);
  EXPECT_EQ(metrics_layout_of("iteration,reward"), std::nullopt);
  EXPECT_EQ(metrics_layout_of(std::string(kCurrent) + ","), std::nullopt);
  EXPECT_EQ(metrics_layout_of(std::string(kCurrent) + "\r"), std::nullopt);
  EXPECT_EQ(metrics_layout_of("avg_reward,iteration,avg_q"), std::nullopt);
}

TEST(MetricsColumns, TheTableIsWellFormed) {
  std::set<std::string_view> names;
  // Each layout is a prefix of the table (a column's layout never precedes the one before
  // it), so an older file's rows line up with the newer header's first columns.
  int previous = 0;
  for (const MetricsColumn& c : metrics_columns()) {
    EXPECT_FALSE(c.name.empty());
    EXPECT_FALSE(c.meaning.empty()) << c.name;
    EXPECT_TRUE(names.insert(c.name).second) << "duplicate column " << c.name;
    EXPECT_EQ(c.name.find(','), std::string_view::npos) << c.name;
    EXPECT_GE(static_cast<int>(c.since), previous) << c.name;
    EXPECT_LE(static_cast<int>(c.since), static_cast<int>(MetricsLayout::Current)) << c.name;
    previous = static_cast<int>(c.since);
  }
  EXPECT_EQ(previous, static_cast<int>(MetricsLayout::Current));  // the newest layout has a column
  // The names other parts read by name are rows of the table.
  for (std::string_view read : {metrics_column::iteration, metrics_column::avg_reward,
                                metrics_column::avg_q, metrics_column::saturated_fraction})
    EXPECT_TRUE(names.count(read)) << read;
  EXPECT_EQ(metrics_columns().front().name, metrics_column::iteration);
}

TEST(MetricsColumns, LogNumbers) {
  EXPECT_EQ(format_log_number(0.1), "0.1");
  EXPECT_EQ(format_log_number(1234567890.5), "1234567890");  // 10 significant digits
  EXPECT_EQ(format_log_number(-1e-300), "-1e-300");
  EXPECT_EQ(format_log_number(std::numeric_limits<double>::quiet_NaN()), "nan");
  EXPECT_EQ(format_log_number(-std::numeric_limits<double>::infinity()), "-inf");
}

// docs/training.md lists every column, in file order, as "- `name`" items (several names on
// one item allowed): the first list after "`metrics.csv` columns", up to its blank line.
TEST(MetricsColumns, DocsListEveryColumnInOrder) {
  const std::string doc =
      cdacn::testing::read_file(std::filesystem::path(CDACN_SOURCE_DIR) / "docs" / "training.md");
  const auto heading = doc.find("`metrics.csv` columns");
  ASSERT_NE(heading, std::string::npos) << "docs/training.md has no '`metrics.csv` columns' list";
  const auto begin = doc.find("\n- ", heading);
  ASSERT_NE(begin, std::string::npos);
  const auto end = doc.find("\n\n", begin);
  const std::string list = doc.substr(begin, end - begin);
  std::vector<std::string> listed;
  for (const std::string& line : cdacn::testing::lines_of(list)) {
    if (line.rfind("- ", 0) != 0) continue;
    // The item's leading names: `a`, `b`, `c`: ... (up to the first character after them
    // that is not a name, a comma or a space).
    std::size_t at = 2;
    while (at < line.size() && line[at] == '`') {
      const auto close = line.find('`', at + 1);
      if (close == std::string::npos) break;
      listed.push_back(line.substr(at + 1, close - at - 1));
      at = close + 1;
      while (at < line.size() && (line[at] == ',' || line[at] == ' ')) ++at;
    }
    if (at == 2) {  // "- iteration (...)": a bare first word
      const auto stop = line.find_first_of(" :(", 2);
      listed.push_back(line.substr(2, stop - 2));
    }
  }
  std::vector<std::string> table;
  for (const MetricsColumn& c : metrics_columns()) table.emplace_back(c.name);
  EXPECT_EQ(listed, table) << "docs/training.md's metrics.csv column list differs from the "
                              "table in src/train/metrics_columns.cpp";
}

}  // namespace
}  // namespace cdacn::train
