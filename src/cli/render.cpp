// cdacn render: one episode of an environment as an animated GIF (and optionally its last
// frame as a PNG).
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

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
using video::kPolicies;
using video::make_policy;
using video::parse_view;
using video::Policy;
using video::record_episode;
using video::View;
using video::view_height;
using video::view_names;
using video::view_width;

struct RenderOptions {
  EnvOptions env;
  std::string out;
  std::string png;
  std::string policy = "scripted";
  std::string steps;  // empty: default_video_steps
  std::string view = "rgb";
  bool force = false;
};

int run(const RenderOptions& o) {
  const env::EnvInfo& info = o.env.info();
  const auto env = o.env.make();
  const std::uint64_t seed = o.env.seed_value();
  const View view = parse_view(o.view);
  const std::int64_t steps = o.steps.empty() ? default_video_steps(env->spec())
                                             : parse_integer(o.steps, "--steps", 1, 1'000'000);
  if (!o.png.empty() && o.png == o.out) throw Error("--png and --out name the same file");
  prepare_output_file(o.out, o.force);
  if (!o.png.empty()) prepare_output_file(o.png, o.force);
  const Policy policy = make_policy(o.policy, info, *env, seed);

  const env::EnvSpec& spec = env->spec();
  const int delay = frame_delay_cs(spec);
  render::GifWriter gif(o.out, view_width(spec, view), view_height(spec, view), delay);
  const EpisodeSummary s = record_episode(*env, policy, seed, steps, view, gif);
  if (!o.png.empty()) render::write_png(o.png, s.last_frame);
  gif.close();  // last, so a failed PNG leaves no GIF either

  std::cout << "wrote " << o.out << ": " << gif.frames() << " frames " << s.last_frame.width << "x"
            << s.last_frame.height << " at " << delay << " cs; " << info.name << ", " << o.policy
            << " policy, seed " << seed << ", " << s.steps << " steps"
            << (s.ended ? " (episode ended)" : "") << ", total reward " << s.total_reward;
  if (!o.png.empty()) std::cout << "; last frame in " << o.png;
  std::cout << "\n";
  return kExitOk;
}

}  // namespace

void add_render_command(CLI::App& app, int& status) {
  auto o = std::make_shared<RenderOptions>();
  auto* cmd = app.add_subcommand("render", "render one episode to an animated GIF");
  add_env_options(*cmd, o->env);
  cmd->add_option("--out", o->out, "the GIF to write")->type_name("FILE.gif")->required();
  cmd->add_option("--png", o->png, "also write the last frame as a PNG")->type_name("FILE.png");
  cmd->add_option("--policy", o->policy, "who acts: scripted (default), random or zero")
      ->check(CLI::IsMember(kPolicies));
  cmd->add_option("--steps", o->steps,
                  "at most this many steps (default: the time limit, at most 1000)")
      ->type_name("N");
  cmd->add_option("--view", o->view,
                  "rgb: the colour frame (default); gray: the 84x84 observation scaled 4x")
      ->check(CLI::IsMember(view_names().labels()));
  cmd->add_flag("--force", o->force, "overwrite existing output files");
  cmd->callback([o, &status] { status = run(*o); });
}

}  // namespace cdacn::cli
