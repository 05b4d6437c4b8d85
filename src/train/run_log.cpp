#include "train/run_log.hpp"

#include <limits>
#include <sstream>

#include "core/error.hpp"

namespace cdacn::train {

namespace fs = std::filesystem;

const char* const kMetricsHeader =
    "iteration,avg_reward,avg_q,eval_return,epsilon,episodes,train_return,critic_loss,"
    "actor_loss,active_fraction,updates";
const char* const kTimingHeader = "iteration,wall_seconds";
const char* const kEpisodesHeader = "episode,iteration,return,length";

namespace {
const char* const kLogNames[] = {"metrics.csv", "episodes.csv", "timing.csv"};
}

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

RunLog::RunLog(const fs::path& run_dir, bool continuing) : dir_(run_dir) {
  const auto mode = std::ios::out | (continuing ? std::ios::app : std::ios::trunc);
  metrics_.open(dir_ / kLogNames[0], mode);
  episodes_.open(dir_ / kLogNames[1], mode);
  timing_.open(dir_ / kLogNames[2], mode);
  if (!metrics_ || !episodes_ || !timing_)
    throw Error("cannot write into output directory '" + dir_.string() + "'");
  if (continuing) return;
  metrics_ << kMetricsHeader << '\n' << std::flush;
  episodes_ << kEpisodesHeader << '\n' << std::flush;
  timing_ << kTimingHeader << '\n' << std::flush;
}

void RunLog::episode(std::int64_t index, std::int64_t iteration, double episode_return,
                     std::int64_t length) {
  episodes_ << index << ',' << iteration << ',' << format_log_number(episode_return) << ','
            << length << '\n';
}

void RunLog::evaluation(const MetricsRow& r) {
  const auto f = format_log_number;
  metrics_ << r.iteration << ',' << f(r.eval.avg_reward) << ',' << f(r.eval.avg_q) << ','
           << f(r.eval.avg_return) << ',' << f(r.epsilon) << ',' << r.episodes << ','
           << f(r.train_return) << ',' << f(r.critic_loss) << ',' << f(r.actor_loss) << ','
           << f(r.active_fraction) << ',' << r.updates << '\n'
           << std::flush;
  episodes_ << std::flush;
  timing_ << r.iteration << ',' << f(r.wall_seconds) << '\n' << std::flush;
}

std::vector<std::pair<std::string, std::uintmax_t>> RunLog::sizes() {
  for (std::ofstream* f : {&metrics_, &episodes_, &timing_}) f->flush();
  std::vector<std::pair<std::string, std::uintmax_t>> out;
  for (const char* name : kLogNames) out.emplace_back(name, fs::file_size(dir_ / name));
  return out;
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
