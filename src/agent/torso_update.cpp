#include "agent/torso_update.hpp"

#include "nn/networks.hpp"

namespace cdacn::agent {

const Names<TorsoUpdate>& torso_update_names() {
  static const Names<TorsoUpdate> names(
      "torso update", {{"two-adam", TorsoUpdate::TwoAdam}, {"summed", TorsoUpdate::Summed}});
  return names;
}

bool shared_torso_trained_by_both(const nn::NetConfig& net) {
  return net.consolidated && net.routing == nn::TorsoRouting::Both;
}

bool shared_torso_in_both_optimizers(const nn::NetConfig& net, TorsoUpdate mode) {
  return shared_torso_trained_by_both(net) && mode == TorsoUpdate::TwoAdam;
}

}  // namespace cdacn::agent
