// cdacn video: one greedy episode of a trained run (its model.pt, in the environment and
// with the observation its config.toml names) as an animated GIF.
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include <torch/torch.h>

#include "cli/commands.hpp"
#include "cli/common.hpp"
#include "core/error.hpp"
#include "core/params.hpp"
#include "env/registry.hpp"
#include "render/image_io.hpp"
#include "train/observer.hpp"
#include "train/trainer.hpp"
#include "video/episode.hpp"

namespace cdacn::cli {

namespace {

using video::default_video_steps;
using video::EpisodeDriver;
using video::EpisodeSummary;
using video::frame_delay_cs;
using video::parse_view;
using video::Policy;
using video::record_episode;
using video::View;
using video::view_height;
using video::view_names;
using video::view_width;

struct VideoOptions {
  std::string run;
  std::string out;
  std::string steps;  // empty: default_video_steps
  std::string seed = "0";
  std::string view = "rgb";
  bool force = false;
};

int run(const VideoOptions& o) {
  const std::uint64_t seed = parse_seed(o.seed, "--seed");
  const View view = parse_view(o.view);
  if (!o.steps.empty()) parse_integer(o.steps, "--steps", 1, 1'000'000);  // fail early
  // Checked before the (slow) model load, so a refused output costs nothing.
  check_output_file(o.out, o.force);

  if (!std::filesystem::is_directory(o.run))
    throw Error("run directory '" + o.run + "' does not exist");
  train::LoadedRun loaded = train::load_run(o.run);
  const auto env = env::make_env(loaded.config.run.env, loaded.config.env_settings);
  const env::EnvSpec& spec = env->spec();
  const std::int64_t steps =
      o.steps.empty() ? default_video_steps(spec) : parse_integer(o.steps, "--steps", 1, 1'000'000);
  train::Observer observer(*env, loaded.config.pixels(),
                           static_cast<int>(loaded.config.net.frames));
  agent::Learner& learner = *loaded.learner;
  const Policy greedy = [&](const env::Env&, std::span<double> action) {
    const torch::Tensor a = learner.act(observer.tensor()).to(torch::kFloat64).contiguous();
    if (a.numel() != static_cast<std::int64_t>(action.size()))
      throw Error("the model's action has " + std::to_string(a.numel()) + " values, " + spec.name +
                  " takes " + std::to_string(action.size()));
    std::copy_n(a.data_ptr<double>(), action.size(), action.begin());
  };
  const EpisodeDriver through_observer{[&](std::uint64_t s) { observer.reset(s); },
                                       [&](std::span<const double> a) { return observer.step(a); }};

  prepare_output_file(o.out, o.force);
  const int delay = frame_delay_cs(spec);
  render::GifWriter gif(o.out, view_width(spec, view), view_height(spec, view), delay);
  const EpisodeSummary s = record_episode(*env, through_observer, greedy, seed, steps, view, gif);
  gif.close();

  std::cout << "wrote " << o.out << ": " << gif.frames() << " frames " << s.last_frame.width << "x"
            << s.last_frame.height << " at " << delay << " cs; "
            << loaded.config.variant().to_string() << " ("
            << train::to_string(loaded.config.run.observation) << ") greedy in " << spec.name
            << ", seed " << seed << ", " << s.steps << " steps"
            << (s.ended ? " (episode ended)" : "") << ", total reward "
            << format_real(s.total_reward) << "\n";
  return kExitOk;
}

}  // namespace

void add_video_command(CLI::App& app, int& status) {
  auto o = std::make_shared<VideoOptions>();
  auto* cmd = app.add_subcommand("video", "one greedy episode of a trained run as a GIF");
  cmd->add_option("--run", o->run, "run directory written by 'cdacn train' (config.toml, model.pt)")
      ->type_name("DIR")
      ->required();
  cmd->add_option("--out", o->out, "the GIF to write")->type_name("FILE.gif")->required();
  cmd->add_option("--steps", o->steps,
                  "at most this many steps (default: the time limit, at most 1000)")
      ->type_name("N");
  cmd->add_option("--seed", o->seed, "seed of reset(seed) (default 0)")->type_name("N");
  cmd->add_option("--view", o->view,
                  "rgb: the colour frame (default); gray: the 84x84 observation scaled 4x")
      ->check(CLI::IsMember(view_names().labels()));
  cmd->add_flag("--force", o->force, "overwrite an existing output file");
  cmd->callback([o, &status] { status = run(*o); });
}

}  // namespace cdacn::cli
