// train::load_run (declared in train/trainer.hpp): a finished run's networks for `cdacn eval`,
// `cdacn video` and Python's Policy.load, checked before and after LibTorch reads model.pt.
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "core/error.hpp"
#include "core/file_io.hpp"
#include "core/hash.hpp"
#include "env/registry.hpp"
#include "train/config_file.hpp"
#include "train/trainer.hpp"

namespace cdacn::train {

namespace fs = std::filesystem;

LoadedRun load_run(const std::string& run_dir) {
  const fs::path cfg_path = fs::path(run_dir) / "config.toml";
  const fs::path model = fs::path(run_dir) / "model.pt";
  if (!fs::exists(cfg_path)) throw Error("no config.toml in run directory '" + run_dir + "'");
  if (!fs::exists(model)) throw Error("no model.pt in run directory '" + run_dir + "'");
  require_regular_input(model, "model");
  LoadedRun r;
  r.config = load_recorded_config(cfg_path.string());
  r.config.validate();
  verify_sidecar(model);  // before LibTorch reads a byte of it
  configure_compute(r.config);
  const env::EnvSpec spec = env::env_spec(r.config.run.env, r.config.env_settings);
  const std::int64_t obs_dim = static_cast<std::int64_t>(spec.observation.size());
  r.learner = std::make_unique<agent::Learner>(r.config.net_config(obs_dim, spec.action_dim),
                                               r.config.learner_config());
  // LibTorch's loader replaces a parameter whose stored shape differs instead of failing, so
  // a config.toml whose widths (features, head_hidden) differ from model.pt's would load
  // networks of model.pt's shape under config.toml's name: the shapes are compared after.
  std::vector<std::pair<std::string, std::vector<std::int64_t>>> built;
  for (const auto& p : r.learner->online()->named_parameters())
    built.emplace_back(p.key(), p.value().sizes().vec());
  const std::string describes = "the networks its config.toml describes (" + r.config.run.env +
                                ", " + r.config.variant().to_string() + ")";
  try {
    torch::load(r.learner->online(), model.string());
  } catch (const c10::Error& e) {
    std::string what = e.what_without_backtrace();
    throw Error("cannot load " + model.string() + " into " + describes + ": " +
                what.substr(0, what.find('\n')));
  }
  const auto shape = [](const std::vector<std::int64_t>& sizes) {
    std::string text;
    for (const auto n : sizes) text += (text.empty() ? "" : "x") + std::to_string(n);
    return "[" + text + "]";
  };
  const auto loaded = r.learner->online()->named_parameters();
  for (const auto& [name, sizes] : built) {
    const torch::Tensor* t = loaded.find(name);
    if (t && t->sizes().vec() == sizes) continue;
    throw Error(model.string() + " does not fit " + describes + ": its " + name + " is " +
                (t ? shape(t->sizes().vec()) : std::string("missing")) + ", the config's is " +
                shape(sizes) + " (config.toml and model.pt are not from the same run)");
  }
  return r;
}

}  // namespace cdacn::train
