// cdacn record: episodes of a scripted teacher (the environment's controller) written as a
// demonstrations file (docs/teachers.md), one summary line per episode.
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/error.hpp"
#include "teach/demonstrations.hpp"
#include "teach/teacher.hpp"

namespace cdacn::cli {

namespace {

struct RecordOptions {
  EnvOptions env;
  std::string teacher = "scripted";
  std::string episodes = "1";
  std::string out;
  std::string steps;  // empty: the env's time limit
  bool force = false;
};

// The episode length: --steps, or the environment's time limit.
std::int64_t episode_steps(const std::string& text, const env::EnvSpec& spec) {
  if (!text.empty()) return parse_integer(text, "--steps", 1, 100'000'000);
  if (spec.max_episode_steps <= 0) throw Error(spec.name + " has no time limit: give --steps");
  return spec.max_episode_steps;
}

int run(const RecordOptions& o) {
  if (o.teacher != "scripted")
    throw Error("--teacher: only 'scripted' can be recorded here (a person: 'cdacn play')");
  const env::EnvInfo& info = o.env.info();
  const auto env = o.env.make();
  const std::uint64_t seed = o.env.seed_value();
  const std::int64_t episodes = parse_integer(o.episodes, "--episodes", 1, 1'000'000);
  const std::int64_t steps = episode_steps(o.steps, env->spec());
  prepare_output_file(o.out, o.force);
  const env::Controller controller = info.make_controller(*env);

  teach::Demonstrations d = teach::demonstrations_for(*env, "scripted");
  for (std::int64_t k = 0; k < episodes; ++k) {
    env::StepResult last;
    d.episodes.push_back(teach::run_controller_episode(
        *env, controller, seed + static_cast<std::uint64_t>(k), steps, &last));
    const teach::DemoEpisode& ep = d.episodes.back();
    char line[256];
    std::snprintf(line, sizeof line, "episode %lld/%lld  seed %llu  return %10.4f  %lld steps%s",
                  static_cast<long long>(k + 1), static_cast<long long>(episodes),
                  static_cast<unsigned long long>(ep.seed), ep.total_reward,
                  static_cast<long long>(ep.actions.size()),
                  last.terminated  ? " (terminated)"
                  : last.truncated ? " (time limit)"
                                   : "");
    std::cout << line << std::endl;
  }
  teach::write_demonstrations(d, o.out, o.force);
  std::cout << "wrote " << o.out << ": " << d.episodes.size() << " episodes, "
            << teach::total_steps(d) << " steps, mean return "
            << teach::total_return(d) / static_cast<double>(d.episodes.size()) << " (" << info.name
            << ", scripted teacher)\n";
  return kExitOk;
}

}  // namespace

void add_record_command(CLI::App& app, int& status) {
  auto o = std::make_shared<RecordOptions>();
  auto* cmd = app.add_subcommand("record",
                                 "record episodes of a scripted teacher as a demonstrations file");
  add_env_options(*cmd, o->env);
  cmd->add_option("--teacher", o->teacher, "who acts: scripted (the env's controller)")
      ->type_name("scripted");
  cmd->add_option("--episodes", o->episodes, "episodes, with seeds S, S+1, ... (default 1)")
      ->type_name("N");
  cmd->add_option("--out", o->out, "the demonstrations file (JSON lines)")
      ->type_name("FILE")
      ->required();
  cmd->add_option("--steps", o->steps,
                  "at most this many steps per episode (default: the time limit)")
      ->type_name("MAX");
  cmd->add_flag("--force", o->force, "overwrite an existing output file");
  cmd->callback([o, &status] { status = run(*o); });
}

}  // namespace cdacn::cli
