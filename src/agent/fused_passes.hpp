#pragma once
// The fused learner's layers (agent/fused_learner.hpp): a network's linear and conv layers read
// from its parameter tensors, the aligned buffers their activations live in, and the forward
// passes of the torso and the two heads over raw arrays (nn/dense.hpp, nn/conv_stack.hpp). The
// update's steps, and the backward passes through these layers, are in fused_learner.cpp.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <vector>

#include <torch/torch.h>

#include "nn/conv_stack.hpp"
#include "nn/dense.hpp"
#include "nn/networks.hpp"

namespace cdacn::agent::fused {

// Eigen's kernels choose where their vectorised loops start from the data's alignment, so
// buffers at different addresses could sum in different orders: every buffer is 64-byte
// aligned, as LibTorch's tensors are, which makes the result independent of where it lives.
template <class T>
struct Aligned64 {
  using value_type = T;
  Aligned64() = default;
  template <class U>
  Aligned64(const Aligned64<U>&) {}
  T* allocate(std::size_t n) {
    return static_cast<T*>(::operator new (n * sizeof(T), std::align_val_t{64}));
  }
  void deallocate(T* p, std::size_t) { ::operator delete (p, std::align_val_t{64}); }
  bool operator==(const Aligned64&) const { return true; }
};
using Buffer = std::vector<float, Aligned64<float>>;

// A linear layer's parameters (torch::nn::Linear's weight [out x in] and bias [out]).
struct Dense {
  torch::Tensor weight, bias;
  std::int64_t in = 0, out = 0;
};
// A conv layer's parameters (torch::nn::Conv2d's weight OIHW and bias [out]) and its shape.
struct Conv {
  torch::Tensor weight, bias;
  nn::conv::Shape shape;
};
// One network's layers, in forward order (torso layers are conv or linear, + leaky ReLU). A
// pixel torso is its conv layers, then its linear layers on their flattened output.
struct Layers {
  std::vector<Conv> conv, critic_conv;     // empty for state torsos
  std::vector<Dense> torso, critic_torso;  // critic_* empty when consolidated
  Dense actor1, actor2, critic1, critic2;
};
// The activations of one forward pass through a stack of layers: each layer's
// pre-activation z and output h, and (critic heads) the concatenated input [features, a]; a
// pixel torso's pass also has its conv stack, which keeps the conv layers' activations.
struct Pass {
  Buffer input;
  std::vector<Buffer> z, h;
  std::unique_ptr<nn::conv::Stack> conv;
};
// d loss / d parameter for each layer of Layers: linear layers in the order of all_layers(),
// conv layers in the order of all_convs().
struct Gradients {
  std::vector<Buffer> weight, bias, conv_weight, conv_bias;
};

float* data(const torch::Tensor& t);

// The linear layers of an ActorCritic by parameter name (nn/networks.cpp registers them as
// torso.layers.<i>, critic_torso.layers.<i>, actor.fc1/fc2, critic.fc1/fc2).
Layers layers_of(nn::ActorCriticImpl& net);
// Every layer of a network, in the order Gradients are indexed: torso, critic torso, actor
// head (actor1, actor2), critic head (critic1, critic2).
std::vector<const Dense*> all_layers(const Layers& l);
// Every conv layer: the torso's, then the critic torso's.
std::vector<const Conv*> all_convs(const Layers& l);
std::size_t actor1_index(const Layers& l);  // actor2: + 1, critic1: + 2, critic2: + 3
Gradients zero_gradients(const Layers& l);

// Sizes a pass for `rows` samples through layers of widths `outs` (and an input of `input`
// columns for a critic head; and a conv stack for `convs`, when given).
void size_pass(Pass& p, std::int64_t rows, const std::vector<std::int64_t>& outs,
               std::int64_t input = 0, const std::vector<Conv>& convs = {}, float slope = 0);
std::vector<std::int64_t> outs_of(const std::vector<Dense>& layers);

// The torso: linear + leaky ReLU per layer. Returns the features (the last output).
const float* torso_forward(const nn::dense::Kernels& k, const std::vector<Dense>& layers,
                           const float* obs, std::int64_t rows, float slope, Pass& p);
// A pixel torso: p.conv's forward pass on the uint8 frames, then torso_forward on its output.
const float* pixel_torso_forward(const nn::dense::Kernels& k, const std::vector<Conv>& convs,
                                 const std::vector<Dense>& layers, const std::uint8_t* frames,
                                 std::int64_t rows, float slope, Pass& p);
// Actor head: tanh(fc2(leaky(fc1(f)))), pi in p.h[1].
const float* actor_forward(const nn::dense::Kernels& k, const Layers& l, const float* f,
                           std::int64_t rows, float slope, Pass& p);
// Critic head: fc2(leaky(fc1([f, a]))), Q in p.h[1] (= p.z[1]).
const float* critic_forward(const nn::dense::Kernels& k, const Layers& l, const float* f,
                            const float* a, std::int64_t rows, std::int64_t features,
                            std::int64_t actions, float slope, Pass& p);

// Adam's hyper-parameters of an optimiser's one group (the learner makes one per optimiser).
const torch::optim::AdamOptions& adam_options(torch::optim::Adam& opt);
// The optimiser's state for `p`, created as torch::optim::Adam::step creates it; Error for a
// (checkpointed) state that is not dense fp32 of the parameter's shape.
torch::optim::AdamParamState& adam_state(torch::optim::Adam& opt, const torch::Tensor& p);

}  // namespace cdacn::agent::fused
