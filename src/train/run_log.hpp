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

namespace cdacn::train {

struct EvalResult {
  double avg_reward = 0;  // per step
  double avg_q = 0;       // Q(s, pi(s)) over the visited states
  std::int64_t episodes = 0;  // episodes finished during the evaluation
  double avg_return = 0;      // mean return of those episodes (NaN if none finished)
  // The greedy actions' size, to tell a learning actor from one stuck at its tanh bound: the
  // mean |a| over every component of every action, and the share of components at
  // |a| >= kSaturatedAction.
  double mean_abs_action = 0;
  double saturated_fraction = 0;
};

inline constexpr double kSaturatedAction = 0.99;

struct MetricsRow {
  std::int64_t iteration = 0;
  EvalResult eval;
  double epsilon = 0;
  std::int64_t episodes = 0;        // training episodes finished so far
  double train_return = 0;          // mean return of the training episodes since the last row
  double critic_loss = 0, actor_loss = 0, active_fraction = 0;  // means since the last row
  std::int64_t updates = 0;
  double wall_seconds = 0;
};

// What a metrics row averages: the learner's statistics and the training episodes' returns
// since the previous row. Actor statistics are means over the updates that updated the actor
// (all of them unless the policy is delayed).
struct RowAccumulator {
  double critic = 0, actor = 0, active = 0, returns = 0;
  std::int64_t updates = 0, actor_updates = 0, episodes = 0;

  void add(const agent::UpdateStats& s);
  void add_episode(double episode_return);
  // The means into `row`; train_return is NaN when no episode ended (0 would be a return).
  void fill(MetricsRow& row) const;
};

// The logs' file names, the only files a checkpoint may cut back.
inline constexpr const char* kLogNames[] = {"metrics.csv", "episodes.csv", "timing.csv"};

extern const char* const kMetricsHeader;
// metrics.csv as runs wrote it before the action columns (mean_abs_action, saturated_fraction):
// a resumed older run goes on writing this layout, so its file stays one table.
extern const char* const kMetricsHeaderWithoutActions;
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
  static void check_rows(const std::filesystem::path& run_dir,
                         const std::vector<std::pair<std::string, std::uintmax_t>>& sizes,
                         std::int64_t evaluations, std::int64_t episodes);
  static void cut_back(const std::filesystem::path& run_dir,
                       const std::vector<std::pair<std::string, std::uintmax_t>>& sizes);

 private:
  std::filesystem::path dir_;
  AppendFile metrics_, episodes_, timing_;
  bool action_columns_ = true;
};

// The number as the logs print it (10 significant digits; "nan" for NaN).
std::string format_log_number(double v);

}  // namespace cdacn::train
