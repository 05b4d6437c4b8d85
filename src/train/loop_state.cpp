#include "train/loop_state.hpp"

#include <nlohmann/json.hpp>

#include "core/error.hpp"

namespace cdacn::train {

std::string progress_to_json(const Progress& p) {
  const LoopState& s = p.loop;
  const RowAccumulator& a = s.since_last_row;
  nlohmann::json files = nlohmann::json::object();
  for (const auto& [name, bytes] : p.log_sizes) files[name] = bytes;
  const nlohmann::json j = {
      {"config", p.config},
      {"iteration", s.iteration},
      {"episode_count", s.episodes},
      {"eval_index", s.evaluations},
      {"episode_return", s.episode_return},
      {"episode_length", s.episode_length},
      {"accumulator",
       {a.critic, a.actor, a.active, a.returns, a.updates, a.actor_updates, a.episodes}},
      {"agent_rng", p.agent_rng},
      {"episode_rng", s.episode_rng},
      {"episode_actions", s.episode_actions},
      {"ou_state", p.ou_state},
      {"learner_updates", p.learner_updates},
      {"noise_rng", p.noise_rng},
      {"wall_seconds", p.wall_seconds},
      {"demonstrations_fingerprint", p.demonstrations_fingerprint},
      {"files", files}};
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
    s.episode_rng = j.at("episode_rng").get<Rng::State>();
    s.episode_actions = j.at("episode_actions").get<std::vector<std::vector<double>>>();
    p.agent_rng = j.at("agent_rng").get<Rng::State>();
    p.noise_rng = j.at("noise_rng").get<Rng::State>();
    p.ou_state = j.at("ou_state").get<std::vector<double>>();
    p.learner_updates = j.at("learner_updates");
    p.wall_seconds = j.at("wall_seconds");
    p.demonstrations_fingerprint = j.at("demonstrations_fingerprint").get<std::uint64_t>();
    for (const auto& [file, bytes] : j.at("files").items())
      p.log_sizes.emplace_back(file, bytes.get<std::uintmax_t>());
    return p;
  } catch (const nlohmann::json::exception& e) {
    throw Error("checkpoint " + name + " is malformed: " + e.what());
  }
}

}  // namespace cdacn::train
