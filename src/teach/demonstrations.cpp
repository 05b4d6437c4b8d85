#include "teach/demonstrations.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_io.hpp"
#include "core/params.hpp"

namespace cdacn::teach {

namespace fs = std::filesystem;

namespace {

// Shortest round-trip text, always a JSON float: "1" would read back as an integer and "-0"
// as the integer 0 (losing the sign of -0.0), so a bare integer gets ".0".
std::string json_real(double v) {
  std::string s = format_real(v);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

bool is_teacher(const std::string& t) {
  return std::find(kTeachers.begin(), kTeachers.end(), t) != kTeachers.end();
}

std::string teachers_text() {
  std::string s;
  for (const auto& t : kTeachers) s += (s.empty() ? "" : ", ") + t;
  return s;
}

// Why an action is not acceptable, or "" if it is.
std::string action_problem(const std::vector<double>& a, std::size_t expected_size) {
  if (a.empty()) return "an action has no values";
  if (a.size() != expected_size)
    return "action has " + std::to_string(a.size()) + " value(s), the first action has " +
           std::to_string(expected_size);
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!std::isfinite(a[i])) return "action value " + std::to_string(i + 1) + " is not finite";
    if (a[i] < -1.0 || a[i] > 1.0)
      return "action value " + std::to_string(i + 1) + " = " + format_real(a[i]) +
             " is outside [-1, 1]";
  }
  return "";
}

void validate_for_writing(const Demonstrations& d) {
  auto fail = [](const std::string& what) { throw Error("cannot write demonstrations: " + what); };
  if (d.env.empty()) fail("no environment name");
  if (!d.env_config.is_object()) fail("env_config is not a JSON object");
  if (!is_teacher(d.teacher))
    fail("unknown teacher '" + d.teacher + "' (known: " + teachers_text() + ")");
  if (d.episodes.empty()) fail("no episodes");
  const std::size_t n =
      d.episodes.front().actions.empty() ? 0 : d.episodes.front().actions.front().size();
  for (std::size_t e = 0; e < d.episodes.size(); ++e) {
    const DemoEpisode& ep = d.episodes[e];
    const std::string where = "episode " + std::to_string(e + 1) + ": ";
    if (ep.actions.empty()) fail(where + "no actions");
    if (!std::isfinite(ep.total_reward)) fail(where + "total_reward is not finite");
    for (std::size_t t = 0; t < ep.actions.size(); ++t) {
      const std::string p = action_problem(ep.actions[t], n);
      if (!p.empty()) fail(where + "step " + std::to_string(t + 1) + ": " + p);
    }
  }
}

std::string header_line(const Demonstrations& d) {
  nlohmann::ordered_json h;
  h["format"] = kFormatName;
  h["version"] = kFormatVersion;
  h["env"] = d.env;
  h["env_config"] = d.env_config;
  h["teacher"] = d.teacher;
  return h.dump();
}

std::string episode_line(const DemoEpisode& ep) {
  std::string s = "{\"seed\":" + std::to_string(ep.seed) + ",\"actions\":[";
  for (std::size_t t = 0; t < ep.actions.size(); ++t) {
    s += t ? ",[" : "[";
    for (std::size_t i = 0; i < ep.actions[t].size(); ++i)
      s += (i ? "," : "") + json_real(ep.actions[t][i]);
    s += ']';
  }
  s += "],\"total_reward\":" + json_real(ep.total_reward) + "}";
  return s;
}

// ---- reading

// nlohmann's message without its "[json.exception.parse_error.101] parse error at line 1, "
// prefix (every line is parsed alone, so its "line 1" would mislead).
std::string json_message(const nlohmann::json::exception& e) {
  std::string what = e.what();
  const auto bracket = what.find("] ");
  if (what.rfind("[json.exception.", 0) == 0 && bracket != std::string::npos)
    what = what.substr(bracket + 2);
  const auto col = what.find("column");
  if (what.rfind("parse error at line", 0) == 0 && col != std::string::npos)
    what = what.substr(col);
  return what;
}

class LineError {
 public:
  LineError(const std::string& path, std::size_t line) : path_(path), line_(line) {}
  [[noreturn]] void operator()(const std::string& what) const {
    throw Error("demonstrations file '" + path_ + "' line " + std::to_string(line_) + ": " + what);
  }

 private:
  const std::string& path_;
  std::size_t line_;
};

void require_exact_keys(const nlohmann::json& j, const std::vector<std::string>& keys,
                        const LineError& fail) {
  for (const auto& k : keys)
    if (!j.contains(k)) fail("missing key '" + k + "'");
  for (const auto& [k, v] : j.items())
    if (std::find(keys.begin(), keys.end(), k) == keys.end()) fail("unknown key '" + k + "'");
}

void parse_header(const nlohmann::json& h, Demonstrations& d, const LineError& fail) {
  if (!h.is_object()) fail("the header is not a JSON object");
  if (!h.contains("format") || h["format"] != kFormatName)
    fail(std::string("not a demonstrations file (the header needs \"format\":\"") + kFormatName +
         "\")");
  require_exact_keys(h, {"format", "version", "env", "env_config", "teacher"}, fail);
  if (!h["version"].is_number_integer() || h["version"].get<std::int64_t>() != kFormatVersion)
    fail("unsupported version " + h["version"].dump() + " (this build reads version " +
         std::to_string(kFormatVersion) + ")");
  if (!h["env"].is_string() || h["env"].get<std::string>().empty())
    fail("\"env\" must be a non-empty string");
  if (!h["env_config"].is_object()) fail("\"env_config\" must be an object");
  if (!h["teacher"].is_string() || !is_teacher(h["teacher"].get<std::string>()))
    fail("\"teacher\" must be one of " + teachers_text() + ", got " + h["teacher"].dump());
  d.env = h["env"].get<std::string>();
  d.env_config = h["env_config"];
  d.teacher = h["teacher"].get<std::string>();
}

double finite_number(const nlohmann::json& v, const std::string& what, const LineError& fail) {
  if (!v.is_number()) fail(what + " is not a number: " + v.dump());
  const double x = v.get<double>();
  if (!std::isfinite(x)) fail(what + " is not finite");
  return x;
}

DemoEpisode parse_episode(const nlohmann::json& j, std::size_t& action_size,
                          const LineError& fail) {
  if (!j.is_object()) fail("an episode must be a JSON object");
  require_exact_keys(j, {"seed", "actions", "total_reward"}, fail);
  DemoEpisode ep;
  if (!j["seed"].is_number_unsigned())
    fail("\"seed\" must be an integer in [0, 2^64), got " + j["seed"].dump());
  ep.seed = j["seed"].get<std::uint64_t>();
  ep.total_reward = finite_number(j["total_reward"], "\"total_reward\"", fail);
  const auto& actions = j["actions"];
  if (!actions.is_array()) fail("\"actions\" must be an array of actions");
  if (actions.empty()) fail("the episode has no actions");
  ep.actions.reserve(actions.size());
  for (std::size_t t = 0; t < actions.size(); ++t) {
    const auto& a = actions[t];
    const std::string where = "step " + std::to_string(t + 1);
    if (!a.is_array()) fail(where + ": an action must be an array of numbers");
    std::vector<double> action;
    action.reserve(a.size());
    for (std::size_t i = 0; i < a.size(); ++i)
      action.push_back(finite_number(a[i], where + " action value " + std::to_string(i + 1), fail));
    if (action_size == 0) action_size = action.size();
    const std::string p = action_problem(action, action_size);
    if (!p.empty()) fail(where + ": " + p);
    ep.actions.push_back(std::move(action));
  }
  return ep;
}

// Names the settings whose values differ ("paddle_speed 3 here, 4 in the file").
std::string config_difference(const nlohmann::json& file, const nlohmann::json& env) {
  std::set<std::string> keys;
  for (const auto& [k, v] : file.items()) keys.insert(k);
  for (const auto& [k, v] : env.items()) keys.insert(k);
  std::string out;
  for (const auto& k : keys) {
    const std::string a = file.contains(k) ? file[k].dump() : "(absent)";
    const std::string b = env.contains(k) ? env[k].dump() : "(absent)";
    if (file.contains(k) && env.contains(k) && file[k] == env[k]) continue;
    out += (out.empty() ? "" : ", ") + k + " = " + a + " in the file, " + b + " here";
  }
  return out;
}

}  // namespace

void write_demonstrations(const Demonstrations& d, const std::string& path, bool force) {
  require_replaceable(path);  // even with force: never a device, a folder or a link
  if (!force && fs::exists(path))
    throw Error("'" + path + "' already exists (use --force to overwrite it)");
  validate_for_writing(d);
  // Atomic (core/atomic_file.hpp): a half-written file would fail to parse, or worse, hold
  // fewer episodes than recorded.
  write_file_atomically(path, [&](std::ostream& out) {
    out << header_line(d) << '\n';
    for (const auto& ep : d.episodes) out << episode_line(ep) << '\n';
  });
}

Demonstrations read_demonstrations(const std::string& path) {
  if (fs::is_directory(path)) throw Error("demonstrations file '" + path + "' is a directory");
  require_regular_input(path, "demonstrations file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot read demonstrations file '" + path + "'");
  Demonstrations d;
  bool have_header = false;
  std::size_t action_size = 0;
  std::size_t number = 0;
  for (std::string line; std::getline(in, line);) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    const LineError fail(path, number);
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const nlohmann::json::exception& e) {
      fail("not valid JSON (" + json_message(e) + ")");
    }
    try {
      if (!have_header) {
        parse_header(j, d, fail);
        have_header = true;
      } else {
        d.episodes.push_back(parse_episode(j, action_size, fail));
      }
    } catch (const nlohmann::json::exception& e) {  // a type nlohmann refuses to convert
      fail("malformed value (" + json_message(e) + ")");
    }
  }
  if (in.bad()) throw Error("cannot read demonstrations file '" + path + "'");
  if (!have_header) throw Error("demonstrations file '" + path + "' is empty");
  if (d.episodes.empty()) throw Error("demonstrations file '" + path + "' has no episodes");
  return d;
}

void check_compatible(const Demonstrations& d, const env::EnvSpec& spec) {
  if (d.env != spec.name)
    throw Error("the demonstrations were recorded in '" + d.env + "', not in '" + spec.name + "'");
  if (d.env_config != spec.config)
    throw Error("the demonstrations were recorded with other " + spec.name +
                " settings: " + config_difference(d.env_config, spec.config));
  for (const auto& ep : d.episodes)
    if (!ep.actions.empty() &&
        ep.actions.front().size() != static_cast<std::size_t>(spec.action_dim))
      throw Error("the demonstrations' actions have " + std::to_string(ep.actions.front().size()) +
                  " value(s), " + spec.name + " takes " + std::to_string(spec.action_dim));
}

void replay_episode(env::Env& env, const DemoEpisode& ep,
                    const std::function<void(const env::StepResult&)>& on_step) {
  replay_episode([&env](std::uint64_t seed) { env.reset(seed); },
                 [&env](std::span<const double> a) { return env.step(a); }, ep, on_step);
}

void replay_episode(const ResetFn& reset, const StepFn& step, const DemoEpisode& ep,
                    const std::function<void(const env::StepResult&)>& on_step) {
  reset(ep.seed);
  double total = 0;
  bool over = false;
  for (std::size_t t = 0; t < ep.actions.size(); ++t) {
    if (over)
      throw Error("demonstration episode with seed " + std::to_string(ep.seed) + " ended after " +
                  std::to_string(t) + " of its " + std::to_string(ep.actions.size()) +
                  " steps on replay (recorded in another environment?)");
    const env::StepResult r = step(ep.actions[t]);
    total += r.reward;
    over = r.done();
    if (on_step) on_step(r);
  }
  const double tolerance = 1e-9 * std::max({1.0, std::abs(total), std::abs(ep.total_reward)});
  if (!(std::abs(total - ep.total_reward) <= tolerance))
    throw Error("demonstration episode with seed " + std::to_string(ep.seed) +
                " replays to a return of " + format_real(total) + ", but " +
                format_real(ep.total_reward) +
                " was recorded (another environment or build, or an edited file)");
}

double total_return(const Demonstrations& d) {
  double s = 0;
  for (const auto& ep : d.episodes) s += ep.total_reward;
  return s;
}

std::int64_t total_steps(const Demonstrations& d) {
  std::int64_t n = 0;
  for (const auto& ep : d.episodes) n += static_cast<std::int64_t>(ep.actions.size());
  return n;
}

}  // namespace cdacn::teach
