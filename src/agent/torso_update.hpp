#pragma once
// How a torso shared by actor and critic is updated, and the one home of "do both losses train
// it" (docs/design.md, "Two Adam updates of the shared torso"). Everything that depends on it
// asks these functions: the learner's optimisers (agent/learner.cpp), both update backends, the
// run's variant name ("-summed", train/train_config.cpp), the bench's FLOP count and per-layer
// timing, and the PyTorch reference's --torso-update (bench/). tests/agent/update_backend_test.cpp
// holds each of those users to them.
#include <string>
#include <string_view>

#include "core/names.hpp"

namespace cdacn::nn {
struct NetConfig;
}

namespace cdacn::agent {

// How steps 6 and 7 of Algorithm 2 update a torso shared by actor and critic (C-DACN with
// routing "both").
//   TwoAdam: the thesis. kappa and theta both contain the torso, and each step is its own
//            Adam update: the actor's Adam steps the torso with dL_A/dtorso at beta, the
//            critic's Adam with dL_C/dtorso at alpha, each with its own moment estimates.
//   Summed:  one backward of L_C + L_A and the torso in the critic's Adam only. A different
//            algorithm (Adam normalises the summed gradient per coordinate, so the larger of
//            the two sets the step), kept to compare against.
// Separate networks, and the routings "critic" and "actor", have no parameter that both losses
// train, so the two modes are the same there.
enum class TorsoUpdate { TwoAdam, Summed };
const Names<TorsoUpdate>& torso_update_names();  // "two-adam", "summed"
inline TorsoUpdate parse_torso_update(std::string_view name) {
  return torso_update_names().parse(name);
}
inline std::string to_string(TorsoUpdate mode) { return torso_update_names().name(mode); }

// Whether both losses train one shared torso: a consolidated network with routing "both". Only
// there does the torso update mode change anything (a "-summed" run differs from the thesis's).
bool shared_torso_trained_by_both(const nn::NetConfig& net);

// Whether the shared torso is in both optimisers, so that it is backpropagated once per loss
// and stepped by both Adams: shared_torso_trained_by_both(net) under TorsoUpdate::TwoAdam.
bool shared_torso_in_both_optimizers(const nn::NetConfig& net, TorsoUpdate mode);

}  // namespace cdacn::agent
