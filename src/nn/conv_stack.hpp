#pragma once
// The conv layers of the pixel torso (thesis Figure 5; nn/networks.hpp) for the fused learner
// (agent/fused_learner.hpp), over oneDNN's primitives with no LibTorch in between: each
// convolution with its leaky ReLU fused in as a post-op, the backward-data and backward-weights
// primitives for its gradients, activations in channels-last (NHWC) layout throughout, and the
// weights in the layout each primitive prefers. The parameters stay LibTorch's tensors (OIHW):
// every pass reorders the current weights into the primitives' layouts, and the weight
// gradients back to OIHW, so Adam, checkpoints and target copies see plain tensors (the cost,
// docs/benchmarks.md "The fused pixel learner").
//
// The maths is TorsoImpl::forward's and autograd's: frames / 255, conv + bias, leaky ReLU, and
// the flatten of NCHW; the leaky ReLU's derivative is read from the output (h > 0 exactly where
// z > 0, for a slope >= 0). Sums run in oneDNN's order, so results agree with LibTorch's to
// rounding; a stack is deterministic for a given thread count.
#include <cstdint>
#include <memory>
#include <vector>

namespace cdacn::nn::conv {

struct Shape {
  std::int64_t in_channels = 0, out_channels = 0, kernel = 0, stride = 1, in_size = 0;
  std::int64_t out_size() const { return (in_size - kernel) / stride + 1; }
};

// One torso's conv layers at one batch size, with the activations of its last forward pass.
class Stack {
 public:
  // Error for a slope below 0, a layer that does not fit its input, or layers that do not chain.
  Stack(std::vector<Shape> layers, std::int64_t rows, float slope);
  ~Stack();
  Stack(const Stack&) = delete;
  Stack& operator=(const Stack&) = delete;

  std::int64_t rows() const;
  // C * H * W of the last layer's output.
  std::int64_t output_size() const;

  // frames: uint8 [rows, C, S, S] (NCHW, as replay keeps them); weights[i] OIHW
  // [out, in, k, k] and biases[i] [out] of layer i. Returns the last layer's output, flattened
  // as torch::nn::Flatten flattens NCHW: [rows, C * H * W], valid until the next forward().
  const float* forward(const std::uint8_t* frames, const std::vector<const float*>& weights,
                       const std::vector<const float*>& biases);
  // The output of the last forward().
  const float* output() const;
  // From d loss / d output (laid out as forward() returned it): the gradient of every layer's
  // weight (OIHW) and bias, at the weights and activations of the last forward(). May be called
  // more than once per forward() (one call per loss). The first layer's input gradient is not
  // computed (nothing trains the frames).
  void backward(const float* d_output, const std::vector<float*>& d_weights,
                const std::vector<float*>& d_biases);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace cdacn::nn::conv
