#pragma once
// A run's three logs (docs/training.md, "Output directory"): metrics.csv, one row per
// evaluation and a pure function of the config; timing.csv, the wall-clock time of each row,
// kept apart so metrics.csv stays reproducible; episodes.csv, one row per training episode.
// Rows are written as they happen (each write checked: a full disk is an Error naming the log)
// and fsynced at every evaluation and checkpoint, so a stopped run loses at most the rows since
// its last checkpoint, which resume() cuts off anyway.
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "agent/learner.hpp"
#include "core/file_io.hpp"
#include "train/metrics_columns.hpp"

namespace cdacn::train {

// What a metrics row averages: the learner's statistics and the training episodes' returns
// since the previous row. Actor statistics are means over the updates that updated the actor
// (all of them unless the policy is delayed); the share of better samples over those that
// measured it (`better_updates`: none for TD).
struct RowAccumulator {
  double critic = 0, actor = 0, active = 0, returns = 0;
  std::int64_t updates = 0, actor_updates = 0, episodes = 0;
  double better = 0;
  std::int64_t better_updates = 0;

  void add(const agent::UpdateStats& s);
  void add_episode(double episode_return);
  // The means into `row`; train_return is NaN when no episode ended (0 would be a return),
  // better_sample_fraction when no update measured it.
  void fill(MetricsRow& row) const;
};

// The logs' file names, the only files a checkpoint may cut back.
inline constexpr const char* kLogNames[] = {"metrics.csv", "episodes.csv", "timing.csv"};

// metrics.csv's header comes from its column table (metrics_columns.hpp); a resumed older run
// goes on writing the layout its header names, so its file stays one table.
extern const char* const kTimingHeader;
extern const char* const kEpisodesHeader;

class RunLog {
 public:
  // Fresh: creates the three files with their headers. Continuing: appends to them, in the
  // layout metrics.csv's header names (Error if it is neither known header).
  RunLog(const std::filesystem::path& run_dir, bool continuing);

  void episode(std::int64_t index, std::int64_t iteration, double episode_return,
               std::int64_t length);
  void evaluation(const MetricsRow& row);  // a metrics and a timing row; fsyncs all three

  // File name and size of each log, fsynced first (what a checkpoint records).
  std::vector<std::pair<std::string, std::uintmax_t>> sizes();
  // Cuts each log back to the recorded size (rows written after a checkpoint); Error when a
  // file is missing or shorter, or a name is not one of the logs.
  // Checks that the first `sizes` bytes of each log are its header and exactly the rows a
  // checkpoint with these counters implies, each complete; Error otherwise. Reads only.
  // With `sha256` (a checkpoint's files_sha256; empty for one from before it) each prefix must
  // also hash to its recorded SHA-256: a digit changed inside a row is refused too.
  static void check_rows(const std::filesystem::path& run_dir,
                         const std::vector<std::pair<std::string, std::uintmax_t>>& sizes,
                         std::int64_t evaluations, std::int64_t episodes,
                         const std::vector<std::pair<std::string, std::string>>& sha256 = {});
  // The SHA-256 (hex) of each log's first `bytes` bytes, for a checkpoint to record.
  static std::vector<std::pair<std::string, std::string>> prefix_sha256(
      const std::filesystem::path& run_dir,
      const std::vector<std::pair<std::string, std::uintmax_t>>& sizes);
  static void cut_back(const std::filesystem::path& run_dir,
                       const std::vector<std::pair<std::string, std::uintmax_t>>& sizes);

 private:
  std::filesystem::path dir_;
  AppendFile metrics_, episodes_, timing_;
  MetricsLayout layout_ = MetricsLayout::Current;
};

}  // namespace cdacn::train
