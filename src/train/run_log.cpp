#include "train/run_log.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "core/error.hpp"
#include "core/hash.hpp"

namespace cdacn::train {

namespace fs = std::filesystem;

namespace {
std::string first_line(const fs::path& f) {
  std::ifstream is(f, std::ios::binary);
  std::string line;
  std::getline(is, line);
  return line;
}
}  // namespace

const char* const kTimingHeader = "iteration,wall_seconds";
const char* const kEpisodesHeader = "episode,iteration,return,length";

void RowAccumulator::add(const agent::UpdateStats& s) {
  critic += s.critic_loss;
  ++updates;
  if (!s.actor_updated) return;
  actor += s.actor_loss;
  active += s.active_fraction;
  ++actor_updates;
  if (std::isnan(s.better_sample_fraction)) return;
  better += s.better_sample_fraction;
  ++better_updates;
}

void RowAccumulator::add_episode(double episode_return) {
  returns += episode_return;
  ++episodes;
}

void RowAccumulator::fill(MetricsRow& row) const {
  const auto mean = [](double sum, std::int64_t n) {
    return n > 0 ? sum / static_cast<double>(n) : 0.0;
  };
  row.critic_loss = mean(critic, updates);
  row.actor_loss = mean(actor, actor_updates);
  row.active_fraction = mean(active, actor_updates);
  row.better_sample_fraction = better_updates > 0 ? better / static_cast<double>(better_updates)
                                                  : std::numeric_limits<double>::quiet_NaN();
  row.train_return = episodes > 0 ? returns / static_cast<double>(episodes)
                                  : std::numeric_limits<double>::quiet_NaN();
}

RunLog::RunLog(const fs::path& run_dir, bool continuing)
    : dir_(run_dir),
      metrics_(dir_ / kLogNames[0], !continuing),
      episodes_(dir_ / kLogNames[1], !continuing),
      timing_(dir_ / kLogNames[2], !continuing) {
  if (continuing) {
    const auto layout = metrics_layout_of(first_line(dir_ / kLogNames[0]));
    if (!layout) throw Error((dir_ / kLogNames[0]).string() + " line 1: not a metrics.csv header");
    layout_ = *layout;
    return;
  }
  metrics_.write(metrics_header(layout_) + '\n');
  episodes_.write(std::string(kEpisodesHeader) + '\n');
  timing_.write(std::string(kTimingHeader) + '\n');
}

void RunLog::episode(std::int64_t index, std::int64_t iteration, double episode_return,
                     std::int64_t length) {
  std::ostringstream row;
  row << index << ',' << iteration << ',' << format_log_number(episode_return) << ',' << length
      << '\n';
  episodes_.write(row.str());
}

void RunLog::evaluation(const MetricsRow& r) {
  const auto f = format_log_number;
  std::ostringstream time;
  time << r.iteration << ',' << f(r.wall_seconds) << '\n';
  metrics_.write(metrics_row_text(r, layout_));
  timing_.write(time.str());
  for (AppendFile* log : {&metrics_, &episodes_, &timing_}) log->sync();
}

std::vector<std::pair<std::string, std::uintmax_t>> RunLog::sizes() {
  std::vector<std::pair<std::string, std::uintmax_t>> out;
  for (AppendFile* log : {&metrics_, &episodes_, &timing_}) {
    log->sync();  // a checkpoint never records rows that are not on the disk
    out.emplace_back(log->path().filename().string(), log->size());
  }
  return out;
}

namespace {
// The first `bytes` bytes of a log; Error when it is shorter or unreadable.
std::string log_prefix(const fs::path& f, const std::string& name, std::uintmax_t bytes) {
  std::error_code ec;
  const auto actual = fs::file_size(f, ec);
  if (ec || actual < bytes) throw Error(name + " is shorter than when the checkpoint was written");
  std::ifstream is(f, std::ios::binary);
  std::string prefix(bytes, '\0');
  if (!is.read(prefix.data(), static_cast<std::streamsize>(bytes)))
    throw Error("cannot read " + f.string());
  return prefix;
}
}  // namespace

std::vector<std::pair<std::string, std::string>> RunLog::prefix_sha256(
    const fs::path& run_dir, const std::vector<std::pair<std::string, std::uintmax_t>>& sizes) {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& [name, bytes] : sizes)
    out.emplace_back(name, sha256_hex(log_prefix(run_dir / name, name, bytes)));
  return out;
}

void RunLog::check_rows(const fs::path& run_dir,
                        const std::vector<std::pair<std::string, std::uintmax_t>>& sizes,
                        std::int64_t evaluations, std::int64_t episodes,
                        const std::vector<std::pair<std::string, std::string>>& sha256) {
  for (const auto& [name, bytes] : sizes) {
    const bool is_episodes = name == kLogNames[1];
    const bool is_metrics = name == kLogNames[0];
    if (!is_metrics && !is_episodes && name != kLogNames[2])
      throw Error("'" + name + "' is not one of the run's logs");
    // Header, the row of iteration 0 and one per later evaluation; or one per episode.
    const std::int64_t rows = is_episodes ? 1 + episodes : 2 + evaluations;
    const std::string prefix = log_prefix(run_dir / name, name, bytes);
    const auto lines = std::count(prefix.begin(), prefix.end(), '\n');
    const std::string first = prefix.substr(0, prefix.find('\n'));
    const bool header_ok = is_metrics    ? metrics_layout_of(first).has_value()
                           : is_episodes ? first == kEpisodesHeader
                                         : first == kTimingHeader;
    if (lines != rows || prefix.back() != '\n' || !header_ok)
      throw Error(name + " does not hold the " + std::to_string(rows) +
                  " lines the checkpoint's counters imply (the log or the checkpoint was edited)");
    for (const auto& [summed, sum] : sha256)
      if (summed == name && sha256_hex(prefix) != sum)
        throw Error(name +
                    " differs from the rows the checkpoint recorded (its SHA-256): the "
                    "log was edited");
  }
}

void RunLog::cut_back(const fs::path& run_dir,
                      const std::vector<std::pair<std::string, std::uintmax_t>>& sizes) {
  for (const auto& [name, bytes] : sizes) {
    bool known = false;
    for (const char* log : kLogNames) known = known || name == log;
    if (!known) throw Error("'" + name + "' is not one of the run's logs");
    const fs::path f = run_dir / name;
    if (!fs::exists(f) || fs::file_size(f) < bytes)
      throw Error(name + " is shorter than when the checkpoint was written");
    fs::resize_file(f, bytes);  // drop rows written after it
  }
}

}  // namespace cdacn::train
