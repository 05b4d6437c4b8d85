#include "agent/update_backend.hpp"

#include <vector>

#include "agent/fused_learner.hpp"
#include "agent/libtorch_learner.hpp"
#include "core/error.hpp"

namespace cdacn::agent {

namespace {

struct BackendEntry {
  Implementation implementation;
  // "" when the backend can run (net, cfg), else why not (one phrase).
  std::string (*unsupported_reason)(const nn::NetConfig& net, const LearnerConfig& cfg);
  std::unique_ptr<UpdateBackend> (*make)(const LearnerParts& parts);
};

template <class Backend>
std::unique_ptr<UpdateBackend> make(const LearnerParts& parts) {
  return std::make_unique<Backend>(parts);
}

// Every backend, in the order `auto` tries them: the first that can run a configuration is
// taken. LibTorch's runs every one, so it comes last.
const std::vector<BackendEntry>& backends() {
  static const std::vector<BackendEntry> table{
      {Implementation::Fused, &FusedLearner::unsupported_reason, &make<FusedLearner>},
      {Implementation::LibTorch, &LibTorchLearner::unsupported_reason, &make<LibTorchLearner>},
  };
  return table;
}

const BackendEntry& entry_of(Implementation implementation) {
  for (const BackendEntry& e : backends())
    if (e.implementation == implementation) return e;
  throw Error("learner implementation '" + to_string(implementation) + "' has no backend");
}

}  // namespace

Implementation resolved_implementation(const nn::NetConfig& net, const LearnerConfig& cfg) {
  if (cfg.implementation != Implementation::Auto) return cfg.implementation;
  for (const BackendEntry& e : backends())
    if (e.unsupported_reason(net, cfg).empty()) return e.implementation;
  throw Error("no learner implementation can run this configuration");  // LibTorch runs all
}

std::unique_ptr<UpdateBackend> make_update_backend(const LearnerParts& parts) {
  const Implementation implementation = resolved_implementation(parts.net, parts.cfg);
  const BackendEntry& e = entry_of(implementation);
  const std::string why = e.unsupported_reason(parts.net, parts.cfg);
  if (!why.empty())
    throw Error("learner implementation '" + to_string(implementation) + "' cannot run " + why +
                " (use auto or libtorch)");
  return e.make(parts);
}

}  // namespace cdacn::agent
