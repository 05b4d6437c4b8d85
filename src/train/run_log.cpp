#include "train/run_log.hpp"

#include <algorithm>
#include <fstream>
#include <limits>
#include <sstream>

#include "core/error.hpp"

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

const char* const kMetricsHeaderWithoutActions =
    "iteration,avg_reward,avg_q,eval_return,epsilon,episodes,train_return,critic_loss,"
    "actor_loss,active_fraction,updates";
const char* const kMetricsHeader =
    "iteration,avg_reward,avg_q,eval_return,epsilon,episodes,train_return,critic_loss,"
    "actor_loss,active_fraction,updates,mean_abs_action,saturated_fraction";
const char* const kTimingHeader = "iteration,wall_seconds";
const char* const kEpisodesHeader = "episode,iteration,return,length";


std::string format_log_number(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

void RowAccumulator::add(const agent::UpdateStats& s) {
  critic += s.critic_loss;
  ++updates;
  if (!s.actor_updated) return;
  actor += s.actor_loss;
  active += s.active_fraction;
  ++actor_updates;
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
  row.train_return = episodes > 0 ? returns / static_cast<double>(episodes)
                                  : std::numeric_limits<double>::quiet_NaN();
}

RunLog::RunLog(const fs::path& run_dir, bool continuing)
    : dir_(run_dir),
      metrics_(dir_ / kLogNames[0], !continuing),
      episodes_(dir_ / kLogNames[1], !continuing),
      timing_(dir_ / kLogNames[2], !continuing) {
  if (continuing) {
    const std::string header = first_line(dir_ / kLogNames[0]);
    if (header == kMetricsHeaderWithoutActions)
      action_columns_ = false;
    else if (header != kMetricsHeader)
      throw Error((dir_ / kLogNames[0]).string() + " line 1: not a metrics.csv header");
    return;
  }
  metrics_.write(std::string(kMetricsHeader) + '\n');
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
  std::ostringstream row, time;
  row << r.iteration << ',' << f(r.eval.avg_reward) << ',' << f(r.eval.avg_q) << ','
      << f(r.eval.avg_return) << ',' << f(r.epsilon) << ',' << r.episodes << ','
      << f(r.train_return) << ',' << f(r.critic_loss) << ',' << f(r.actor_loss) << ','
      << f(r.active_fraction) << ',' << r.updates;
  if (action_columns_)
    row << ',' << f(r.eval.mean_abs_action) << ',' << f(r.eval.saturated_fraction);
  row << '\n';
  time << r.iteration << ',' << f(r.wall_seconds) << '\n';
  metrics_.write(row.str());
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

void RunLog::check_rows(const fs::path& run_dir,
                        const std::vector<std::pair<std::string, std::uintmax_t>>& sizes,
                        std::int64_t evaluations, std::int64_t episodes) {
  for (const auto& [name, bytes] : sizes) {
    const bool is_episodes = name == kLogNames[1];
    const bool is_metrics = name == kLogNames[0];
    const char* header = is_metrics           ? kMetricsHeader
                         : is_episodes        ? kEpisodesHeader
                         : name == kLogNames[2] ? kTimingHeader : nullptr;
    if (!header) throw Error("'" + name + "' is not one of the run's logs");
    // Header, the row of iteration 0 and one per later evaluation; or one per episode.
    const std::int64_t rows = is_episodes ? 1 + episodes : 2 + evaluations;
    const fs::path f = run_dir / name;
    std::error_code ec;
    const auto actual = fs::file_size(f, ec);
    if (ec || actual < bytes) throw Error(name + " is shorter than when the checkpoint was written");
    std::ifstream is(f, std::ios::binary);
    std::string prefix(bytes, '\0');
    if (!is.read(prefix.data(), static_cast<std::streamsize>(bytes)))
      throw Error("cannot read " + f.string());
    const auto lines = std::count(prefix.begin(), prefix.end(), '\n');
    const auto starts_with = [&](const char* h) {
      return prefix.rfind(std::string(h) + '\n', 0) == 0;
    };
    const bool header_ok =
        starts_with(header) || (is_metrics && starts_with(kMetricsHeaderWithoutActions));
    if (lines != rows || prefix.back() != '\n' || !header_ok)
      throw Error(name + " does not hold the " + std::to_string(rows) +
                  " lines the checkpoint's counters imply (the log or the checkpoint was edited)");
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
