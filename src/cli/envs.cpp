// cdacn envs: every registered environment, its spec and its settings.
#include <iostream>
#include <string>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/error.hpp"

namespace cdacn::cli {

namespace {

std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

void print_env(const env::EnvInfo& info, std::ostream& out) {
  out << info.name << ": " << info.description << "\n";
  try {
    const env::EnvSpec s = info.spec({});
    out << "  action dim " << s.action_dim << " (in [-1, 1]), observation size "
        << s.observation.size() << " (" << joined(s.observation_names) << "), time limit ";
    if (s.max_episode_steps > 0)
      out << s.max_episode_steps << " steps\n";
    else
      out << "none\n";
    out << "  physical state (--state): " << joined(s.physical_state_names) << "\n";
    out << "  pixels 84x84 gray, colour frame " << s.rgb_width << "x" << s.rgb_height << "\n";
  } catch (const Error& e) {
    out << "  not available: " << e.what() << "\n";
  }
  out << "  settings (--set KEY=VALUE):\n";
  try {
    for (const auto& line : info.describe_settings()) out << "    " << line << "\n";
  } catch (const Error& e) {
    out << "    not available: " << e.what() << "\n";
  }
}

}  // namespace

void add_envs_command(CLI::App& app, int& status) {
  auto* cmd = app.add_subcommand("envs", "list the environments, their specs and settings");
  cmd->callback([&status] {
    bool first = true;
    for (const auto& info : env::registered_envs()) {
      if (!first) std::cout << "\n";
      first = false;
      print_env(info, std::cout);
    }
    status = kExitOk;
  });
}

}  // namespace cdacn::cli
