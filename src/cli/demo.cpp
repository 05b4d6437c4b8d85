// cdacn demo: every registered environment driven by its scripted controller, as a GIF and a
// PNG per environment, with one summary line each.
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/error.hpp"
#include "render/image_io.hpp"
#include "video/episode.hpp"

namespace cdacn::cli {

namespace {

using video::default_video_steps;
using video::EpisodeSummary;
using video::frame_delay_cs;
using video::make_policy;
using video::Policy;
using video::record_episode;
using video::View;

struct DemoOptions {
  std::string out = "out/demo";
  std::string steps;  // empty: each env's default_video_steps
  std::string seed = "0";
  std::vector<std::string> envs;  // empty: all registered
};

// Records one environment; Error if its factory, controller or the files fail.
std::string demo_env(const env::EnvInfo& info, const std::filesystem::path& dir,
                     const std::string& steps_text, std::uint64_t seed) {
  const auto start = std::chrono::steady_clock::now();
  const auto env = info.make({});
  const std::int64_t steps = steps_text.empty()
                                 ? default_video_steps(env->spec())
                                 : parse_integer(steps_text, "--steps", 1, 1'000'000);
  const Policy policy = make_policy("scripted", info, *env, seed);
  const std::string gif_path = (dir / (info.name + ".gif")).string();
  const std::string png_path = (dir / (info.name + ".png")).string();
  render::GifWriter gif(gif_path, env->spec().rgb_width, env->spec().rgb_height,
                        frame_delay_cs(env->spec()));
  const EpisodeSummary s = record_episode(*env, policy, seed, steps, View::Rgb, gif);
  render::write_png(png_path, s.last_frame);
  gif.close();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  char line[512];
  std::snprintf(
      line, sizeof line, "%-18s %6lld steps  total reward %10.3f  mean %8.4f/step  %6.2f s  %s",
      info.name.c_str(), static_cast<long long>(s.steps), s.total_reward,
      s.steps > 0 ? s.total_reward / static_cast<double>(s.steps) : 0.0, seconds, gif_path.c_str());
  return line;
}

int run(const DemoOptions& o) {
  const std::uint64_t seed = parse_seed(o.seed, "--seed");
  if (!o.steps.empty()) parse_integer(o.steps, "--steps", 1, 1'000'000);  // fail early
  std::vector<const env::EnvInfo*> chosen;
  if (o.envs.empty()) {
    for (const auto& info : env::registered_envs()) chosen.push_back(&info);
  } else {
    for (const auto& name : o.envs) {
      const env::EnvInfo* info = &env::env_info(name);
      if (std::find(chosen.begin(), chosen.end(), info) == chosen.end()) chosen.push_back(info);
    }
  }
  const std::filesystem::path dir(o.out);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    throw Error("cannot create the output directory '" + o.out +
                "': " + (ec ? ec.message() : std::string("not a directory")));
  // A folder it cannot write to (read-only file system, immutable, no permission) is one error
  // before any environment runs, not one per environment. access() reports EROFS and an
  // immutable inode (EPERM) even to root.
  if (access(dir.c_str(), W_OK | X_OK) != 0)
    throw Error("cannot write to the output directory '" + o.out + "': " + std::strerror(errno));

  int failures = 0;
  for (const env::EnvInfo* info : chosen) {
    try {
      std::cout << demo_env(*info, dir, o.steps, seed) << std::endl;
    } catch (const Error& e) {
      std::cout.flush();
      const std::string msg = e.what();  // most already start with the env's name
      print_error(msg.rfind(info->name + ":", 0) == 0 ? msg : info->name + ": " + msg);
      ++failures;
    }
  }
  return failures == 0 ? kExitOk : kExitFailed;
}

}  // namespace

void add_demo_command(CLI::App& app, int& status) {
  auto o = std::make_shared<DemoOptions>();
  auto* cmd = app.add_subcommand(
      "demo", "every environment with its scripted controller: DIR/<env>.gif and DIR/<env>.png");
  cmd->add_option("--out", o->out, "output directory (default out/demo; its files are replaced)")
      ->type_name("DIR");
  cmd->add_option("--steps", o->steps,
                  "at most this many steps per env (default: its time limit, at most 1000)")
      ->type_name("N");
  cmd->add_option("--seed", o->seed, "seed of reset(seed) (default 0)")->type_name("N");
  cmd->add_option("--env", o->envs, "only these environments (repeatable; default: all)")
      ->type_name("NAME")
      ->allow_extra_args(false);
  cmd->callback([o, &status] { status = run(*o); });
}

}  // namespace cdacn::cli
