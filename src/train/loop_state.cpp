#include "train/loop_state.hpp"

#include <algorithm>
#include <cmath>
#include <set>

#include <nlohmann/json.hpp>

#include "core/error.hpp"

namespace cdacn::train {

std::string progress_to_json(const Progress& p) {
  const LoopState& s = p.loop;
  const RowAccumulator& a = s.since_last_row;
  nlohmann::json files = nlohmann::json::object();
  for (const auto& [name, bytes] : p.log_sizes) files[name] = bytes;
  nlohmann::json j = {
      {"config", p.config},
      {"iteration", s.iteration},
      {"episode_count", s.episodes},
      {"eval_index", s.evaluations},
      {"episode_return", s.episode_return},
      {"episode_length", s.episode_length},
      {"accumulator",
       {a.critic, a.actor, a.active, a.returns, a.updates, a.actor_updates, a.episodes}},
      {"accumulator_better", {a.better, a.better_updates}},
      {"agent_rng", p.agent_rng},
      {"episode_rng", s.episode_rng},
      {"episode_actions", s.episode_actions},
      {"ou_state", p.ou_state},
      {"learner_updates", p.learner_updates},
      {"noise_rng", p.noise_rng},
      {"wall_seconds", p.wall_seconds},
      {"demonstrations_fingerprint", p.demonstrations_fingerprint},
      {"files", files}};
  // Only when true: a checkpoint without an interrupted evaluation reads as before.
  if (s.evaluation_pending) j["evaluation_pending"] = true;
  if (!p.learner.empty()) j["learner"] = p.learner;
  if (!p.log_sha256.empty()) {
    nlohmann::json sums = nlohmann::json::object();
    for (const auto& [name, sum] : p.log_sha256) sums[name] = sum;
    j["files_sha256"] = sums;
  }
  return j.dump();
}

Progress progress_from_json(const std::string& text, const std::string& name) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    throw Error("checkpoint " + name + " is corrupt");
  }
  try {
    Progress p;
    LoopState& s = p.loop;
    p.config = j.at("config").get<std::string>();
    s.iteration = j.at("iteration");
    s.episodes = j.at("episode_count");
    s.evaluations = j.at("eval_index");
    s.episode_return = j.at("episode_return");
    s.episode_length = j.at("episode_length");
    const auto& a = j.at("accumulator");
    s.since_last_row = RowAccumulator{a.at(0).get<double>(),       a.at(1).get<double>(),
                                      a.at(2).get<double>(),       a.at(3).get<double>(),
                                      a.at(4).get<std::int64_t>(), a.at(5).get<std::int64_t>(),
                                      a.at(6).get<std::int64_t>()};
    // Checkpoints from before better_sample_fraction have none: the run they belong to writes
    // a layout without that column (RunLog), so the sums start at 0.
    if (j.contains("accumulator_better")) {
      const auto& b = j.at("accumulator_better");
      s.since_last_row.better = b.at(0).get<double>();
      s.since_last_row.better_updates = b.at(1).get<std::int64_t>();
    }
    s.episode_rng = j.at("episode_rng").get<Rng::State>();
    s.episode_actions = j.at("episode_actions").get<std::vector<std::vector<double>>>();
    p.agent_rng = j.at("agent_rng").get<Rng::State>();
    p.noise_rng = j.at("noise_rng").get<Rng::State>();
    p.ou_state = j.at("ou_state").get<std::vector<double>>();
    p.learner_updates = j.at("learner_updates");
    p.wall_seconds = j.at("wall_seconds");
    p.demonstrations_fingerprint = j.at("demonstrations_fingerprint").get<std::uint64_t>();
    if (j.contains("evaluation_pending"))
      s.evaluation_pending = j.at("evaluation_pending").get<bool>();
    for (const auto& [file, bytes] : j.at("files").items())
      p.log_sizes.emplace_back(file, bytes.get<std::uintmax_t>());
    if (j.contains("learner")) p.learner = j.at("learner").get<std::string>();
    if (j.contains("files_sha256"))
      for (const auto& [file, sum] : j.at("files_sha256").items())
        p.log_sha256.emplace_back(file, sum.get<std::string>());
    return p;
  } catch (const nlohmann::json::exception& e) {
    throw Error("checkpoint " + name + " is malformed: " + e.what());
  }
}

void check_progress(const Progress& p, const ProgressBounds& b, const std::string& name) {
  const auto bad = [&](const std::string& what) {
    throw Error("checkpoint " + name + " is inconsistent: " + what);
  };
  const auto within = [&](const char* field, std::int64_t v, std::int64_t lo, std::int64_t hi) {
    if (v < lo || v > hi)
      bad(std::string(field) + " = " + std::to_string(v) + " is outside [" + std::to_string(lo) +
          ", " + std::to_string(hi) + "]");
  };
  const auto finite = [&](const char* field, double v) {
    if (!std::isfinite(v)) bad(std::string(field) + " is not finite");
  };
  const LoopState& s = p.loop;
  // A checkpoint is written after an iteration and never at the last one, unless the last
  // one's evaluation was interrupted; an interrupted evaluation is one the protocol holds at
  // that iteration, and not yet counted.
  within("iteration", s.iteration, 1, s.evaluation_pending ? b.iterations : b.iterations - 1);
  if (s.evaluation_pending && s.iteration % b.eval_every != 0)
    bad("evaluation_pending at iteration " + std::to_string(s.iteration) +
        ", which has no evaluation (eval_every " + std::to_string(b.eval_every) + ")");
  within("episode_count", s.episodes, 0, s.iteration);
  const std::int64_t done_evaluations = s.iteration / b.eval_every - (s.evaluation_pending ? 1 : 0);
  within("eval_index", s.evaluations, done_evaluations, done_evaluations);
  within("episode_length", s.episode_length, 0,
         b.max_episode_steps > 0 ? std::min(b.max_episode_steps, s.iteration) : s.iteration);
  if (static_cast<std::int64_t>(s.episode_actions.size()) != s.episode_length)
    bad("episode_actions holds " + std::to_string(s.episode_actions.size()) +
        " actions for an episode of " + std::to_string(s.episode_length) + " steps");
  for (const auto& a : s.episode_actions) {
    if (static_cast<std::int64_t>(a.size()) != b.action_dim)
      bad("an action of episode_actions has " + std::to_string(a.size()) + " values, not " +
          std::to_string(b.action_dim));
    for (double x : a)
      if (!std::isfinite(x) || x < -1.0 || x > 1.0) bad("an action is outside [-1, 1]");
  }
  finite("episode_return", s.episode_return);
  const RowAccumulator& a = s.since_last_row;
  within("accumulator updates", a.updates, 0, std::min(s.iteration, b.eval_every));
  within("accumulator actor updates", a.actor_updates, 0, a.updates);
  within("accumulator episodes", a.episodes, 0, s.episodes);
  for (double v : {a.critic, a.actor, a.active, a.returns}) finite("accumulator", v);
  within("accumulator better updates", a.better_updates, 0, a.actor_updates);
  if (!(a.better >= 0 && a.better <= static_cast<double>(a.better_updates)))
    bad("accumulator_better's sum is outside [0, its update count]");
  within("learner_updates", p.learner_updates, 0, s.iteration);
  if (!p.ou_state.empty() && static_cast<std::int64_t>(p.ou_state.size()) != b.action_dim)
    bad("ou_state has " + std::to_string(p.ou_state.size()) + " values, not " +
        std::to_string(b.action_dim));
  for (double v : p.ou_state) finite("ou_state", v);
  if (!std::isfinite(p.wall_seconds) || p.wall_seconds < 0) bad("wall_seconds is not a duration");
  if (!p.learner.empty()) {
    bool backend = false;
    for (const agent::Implementation i : agent::implementation_names().values())
      backend = backend || (i != agent::Implementation::Auto &&
                            agent::implementation_names().name(i) == p.learner);
    if (!backend) bad("learner '" + p.learner + "' is not a learner backend (libtorch, fused)");
  }
  for (const Rng::State* r : {&p.agent_rng, &p.noise_rng, &s.episode_rng})
    if (std::all_of(r->begin(), r->end(), [](std::uint64_t w) { return w == 0; }))
      bad("an RNG state is all zeros (xoshiro256** cannot run from it)");
  std::set<std::string> logs, summed;
  for (const auto& [file, bytes] : p.log_sizes) logs.insert(file);
  for (const auto& [file, sum] : p.log_sha256) summed.insert(file);
  if (logs != std::set<std::string>(std::begin(kLogNames), std::end(kLogNames)) ||
      logs.size() != p.log_sizes.size())
    bad("\"files\" must name metrics.csv, episodes.csv and timing.csv, each once");
  if (!p.log_sha256.empty() && (summed != logs || summed.size() != p.log_sha256.size()))
    bad("\"files_sha256\" must name the files of \"files\", each once");
}

}  // namespace cdacn::train
