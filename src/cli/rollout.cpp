// cdacn rollout: steps an environment through the actions in a CSV file from a given state
// and prints one JSON object per step (docs/cli.md has the contract).
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/error.hpp"

namespace cdacn::cli {

namespace {

struct RolloutOptions {
  EnvOptions env;
  std::string state;
  CLI::Option* state_given = nullptr;  // without --state: the state reset(seed) drew
  std::string actions;                 // "-": standard input
};

bool skipped_line(const std::string& line) {
  const auto first = line.find_first_not_of(" \t\r");
  return first == std::string::npos || line[first] == '#';
}

// Every action of the file, validated before anything runs, so a bad line 50 prints nothing.
std::vector<std::vector<double>> read_actions(std::istream& in, const std::string& path,
                                              int action_dim, const std::string& env_name) {
  std::vector<std::vector<double>> actions;
  std::string line;
  for (std::int64_t number = 1; std::getline(in, line); ++number) {
    if (skipped_line(line)) continue;
    const std::string where = "actions file '" + path + "' line " + std::to_string(number);
    auto values = parse_reals(line, where);
    if (values.size() != static_cast<std::size_t>(action_dim))
      throw Error(where + ": " + std::to_string(values.size()) + " values, expected " +
                  std::to_string(action_dim) + " (the action dimension of " + env_name + ")");
    actions.push_back(std::move(values));
  }
  if (in.bad()) throw Error("cannot read actions file '" + path + "': read error");
  return actions;
}

std::vector<std::vector<double>> read_actions(const std::string& path, int action_dim,
                                              const std::string& env_name) {
  if (path == "-") return read_actions(std::cin, "-", action_dim, env_name);
  if (std::filesystem::is_directory(path))
    throw Error("cannot read actions file '" + path + "': it is a directory");
  std::ifstream in(path);
  if (!in) throw Error("cannot read actions file '" + path + "': " + std::strerror(errno));
  return read_actions(in, path, action_dim, env_name);
}

void print_step(std::ostream& out, std::int64_t t, const env::Env& env, const env::StepResult& r) {
  // ordered_json keeps the documented key order; doubles are printed in the shortest form
  // that parses back to the same bits.
  nlohmann::ordered_json j;
  j["t"] = t;
  j["state"] = env.physical_state();
  j["reward"] = r.reward;
  j["terminated"] = r.terminated;
  j["truncated"] = r.truncated;
  out << j.dump() << '\n';
}

int run(const RolloutOptions& o) {
  const auto env = o.env.make();
  const std::uint64_t seed = o.env.seed_value();
  std::vector<double> state;
  const bool has_state = o.state_given->count() > 0;
  if (has_state) state = parse_reals(o.state, "--state");
  const auto actions = read_actions(o.actions, env->spec().action_dim, env->spec().name);
  env->reset(seed);
  if (has_state) {
    try {
      env->set_physical_state(state);
    } catch (const Error& e) {
      throw Error(std::string("--state: ") + e.what());
    }
  }
  for (std::size_t i = 0; i < actions.size(); ++i) {
    const env::StepResult r = env->step(actions[i]);  // the env clips to [-1, 1]
    const auto t = static_cast<std::int64_t>(i) + 1;
    try {
      // JSON has no NaN or infinity (nlohmann would print null): a step whose state or reward
      // is not finite (the physics overflowed, e.g. from a huge --state) ends the rollout with
      // an error naming the step and the values, after the steps before it.
      env::require_finite_step(*env, r, "step " + std::to_string(t));
    } catch (const Error&) {
      std::cout.flush();  // the steps before it, then the one error line
      throw;
    }
    print_step(std::cout, t, *env, r);
    if (r.done()) break;  // the episode is over: the rest of the file is not used
  }
  return kExitOk;
}

}  // namespace

void add_rollout_command(CLI::App& app, int& status) {
  auto o = std::make_shared<RolloutOptions>();
  auto* cmd = app.add_subcommand(
      "rollout", "step an environment through a CSV file of actions, one JSON line per step");
  add_env_options(*cmd, o->env);
  o->state_given =
      cmd->add_option("--state", o->state,
                      "comma-separated physical state to start from (default: the reset state)")
          ->type_name("V1,V2,...");
  cmd->add_option("--actions", o->actions,
                  "CSV file ('-': stdin), one action (action-dim numbers) per line; '#' lines "
                  "and blank lines are skipped")
      ->type_name("FILE")
      ->required();
  cmd->callback([o, &status] { status = run(*o); });
}

}  // namespace cdacn::cli
