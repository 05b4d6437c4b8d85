// cdacn check: runs the environment checker (env/env_checker.hpp) and prints its report.
#include <iostream>
#include <memory>
#include <string>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/error.hpp"
#include "env/env_checker.hpp"

namespace cdacn::cli {

namespace {

struct CheckCommandOptions {
  EnvOptions env;
  std::string steps = "100000";
  std::string render_every = "100";
};

int run(const CheckCommandOptions& o) {
  const auto env = o.env.make();
  env::CheckOptions opt;
  opt.seed = o.env.seed_value();
  opt.steps = parse_integer(o.steps, "--steps", 1, 1'000'000'000);
  opt.render_every = parse_integer(o.render_every, "--render-every", 0, 1'000'000'000);
  env::CheckReport r;
  try {
    r = env::check_env(*env, opt);
  } catch (const Error& e) {  // a contract violation: the command ran, the env failed
    print_error(e.what());
    return kExitFailed;
  }
  std::cout << env->spec().name << ": env check passed\n"
            << "  steps " << r.steps << ", episodes finished " << r.episodes << " (terminated "
            << r.terminations << ", truncated " << r.episodes - r.terminations << ")\n"
            << "  reward range [" << r.min_reward << ", " << r.max_reward << "]\n";
  return kExitOk;
}

}  // namespace

void add_check_command(CLI::App& app, int& status) {
  auto o = std::make_shared<CheckCommandOptions>();
  auto* cmd = app.add_subcommand("check",
                                 "drive an environment with random actions and check its contract");
  add_env_options(*cmd, o->env);
  cmd->add_option("--steps", o->steps, "steps to run (default 100000)")->type_name("N");
  cmd->add_option("--render-every", o->render_every,
                  "render the 84x84 frame every N steps, 0 never (default 100)")
      ->type_name("N");
  cmd->callback([o, &status] { status = run(*o); });
}

}  // namespace cdacn::cli
