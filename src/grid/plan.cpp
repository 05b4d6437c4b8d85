#include "grid/plan.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "core/error.hpp"
#include "train/config_file.hpp"
#include "train/presets.hpp"

namespace cdacn::grid {

namespace fs = std::filesystem;
using train::apply_baseline;
using train::load_recorded_config;
using train::preset;
using train::TrainConfig;

const Names<bool>& architecture_names() {
  static const Names<bool> names("architecture", {{"consolidated", true}, {"separate", false}});
  return names;
}

std::string to_string(RunStatus s) {
  switch (s) {
    case RunStatus::New: return "new";
    case RunStatus::Interrupted: return "interrupted";
    case RunStatus::Finished: return "finished";
  }
  return "?";
}

TrainConfig base_config(const std::string& env, const std::string& observation) {
  return base_config(env, train::observation_names().parse(observation));
}

TrainConfig base_config(const std::string& env, train::Observation kind) {
  const std::string observation = train::to_string(kind);
  const auto names = train::preset_names();
  const auto has = [&](const std::string& n) {
    return std::find(names.begin(), names.end(), n) != names.end();
  };
  if (has(env + "-" + observation)) return preset(env + "-" + observation);
  if (!has(env + "-state"))
    throw Error("grid: no preset for environment '" + env +
                "' (presets exist for acrobot, "
                "bounce, pendulum)");
  TrainConfig c = preset(env + "-state");
  c.run.observation = kind;
  return c;
}

namespace {
template <class T>
void require_unique(const std::vector<T>& v, const std::string& what) {
  if (v.empty()) throw Error("grid: no " + what + " given");
  if (std::set<T>(v.begin(), v.end()).size() != v.size())
    throw Error("grid: " + what + " listed twice");
}

// The learner implementation a config runs; net_config's sizes do not enter it.
agent::Implementation runs_on(const TrainConfig& c) {
  return agent::resolved_implementation(c.net_config(0, 0), c.learner_config());
}

bool same_run(TrainConfig recorded, TrainConfig planned) {
  recorded.learner.implementation = runs_on(recorded);
  planned.learner.implementation = runs_on(planned);
  return recorded.to_toml() == planned.to_toml();
}

void add_run(std::vector<GridRun>& out, TrainConfig c, const GridSpec& spec,
             const std::string& root, std::int64_t seed) {
  c.run.seed = seed;
  for (const auto& [k, v] : spec.overrides) c.set(k, v);
  c.validate();
  GridRun r;
  r.group = c.run.env + "-" + train::to_string(c.run.observation);
  r.variant = c.variant().to_string();
  r.seed = seed;
  r.dir = (fs::path(root) / r.group / r.variant / ("seed" + std::to_string(seed))).string();
  const fs::path cfg = fs::path(r.dir) / "config.toml";
  if (fs::exists(cfg)) {
    // Compared as resolved configs, not text: a key added by a later version of cdacn (absent
    // from an older run's file) takes the value that reproduces the older behaviour.
    // The learner is compared as the implementation it runs: a run recorded before
    // run.learner existed reads as libtorch, and the grid's `auto` is LibTorch too wherever the
    // fused learner does not apply (pixels, bf16, TD3), so such a run resumes.
    if (!same_run(load_recorded_config(cfg.string()), c))
      throw Error("grid: " + r.dir +
                  " holds a run with another configuration than this grid's "
                  "(use another --out, or the same options as before)");
    r.status =
        fs::exists(fs::path(r.dir) / "model.pt") ? RunStatus::Finished : RunStatus::Interrupted;
  } else if (fs::exists(r.dir) && !fs::is_empty(r.dir)) {
    throw Error("grid: " + r.dir + " exists and is not a run directory");
  }
  r.config = std::move(c);
  for (const auto& other : out)
    if (other.dir == r.dir) throw Error("grid: two runs would share " + r.dir);
  out.push_back(std::move(r));
}
}  // namespace

std::vector<GridRun> plan_grid(const GridSpec& spec, const std::string& root) {
  require_unique(spec.envs, "environments");
  if (spec.rules.empty() && spec.baselines.empty()) throw Error("grid: no rules and no baselines");
  if (!spec.rules.empty()) require_unique(spec.rules, "rules");
  require_unique(spec.consolidated, "architectures");
  require_unique(spec.seeds, "seeds");
  if (!spec.baselines.empty()) require_unique(spec.baselines, "baselines");
  std::vector<GridRun> runs;
  for (std::int64_t seed : spec.seeds) {
    for (const auto& env : spec.envs) {
      const TrainConfig base = base_config(env, spec.observation);
      for (bool consolidated : spec.consolidated) {
        for (const agent::ActorRule rule : spec.rules) {
          const agent::Variant v{.consolidated = consolidated, .rule = rule};
          add_run(runs, train::config_for(v, base), spec, root, seed);
        }
      }
      for (const auto& name : spec.baselines) {
        // On Pendulum-v1 from state the tuned preset; elsewhere the algorithm's switches on
        // the environment's own settings.
        const agent::Variant v = train::baseline_variant(name);
        const bool tuned = env == "pendulum" && spec.observation == train::Observation::State;
        add_run(runs, train::config_for(v, tuned ? preset(name) : base), spec, root, seed);
      }
    }
  }
  return runs;
}

}  // namespace cdacn::grid
