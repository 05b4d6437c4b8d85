// The fused learner's conv layers over oneDNN (nn/conv_stack.hpp): by hand on a small input,
// against LibTorch's conv2d + leaky ReLU + flatten and its autograd at the thesis's sizes, and
// its refusals.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include <torch/torch.h>

#include "core/error.hpp"
#include "nn/conv_stack.hpp"

namespace cdacn::nn::conv {
namespace {

// x = frames / 255 = [[1, 1, 0], [0, 1, 0], [0, 0, 1]]; two output channels of a 2x2 kernel,
// stride 1: w0 = [[1, 2], [3, 4]], b0 = -4.5; w1 = all ones, b1 = 0; leaky slope 0.1.
TEST(ConvStack, ForwardAndBackwardByHand) {
  Stack s({{1, 2, 2, 1, 3}}, 1, 0.1f);
  EXPECT_EQ(s.output_size(), 8);
  const std::vector<std::uint8_t> frames{255, 255, 0, 0, 255, 0, 0, 0, 255};
  const std::vector<float> w{1, 2, 3, 4, 1, 1, 1, 1}, b{-4.5f, 0};
  const float* h = s.forward(frames.data(), {w.data()}, {b.data()});
  // Channel 0: the windows sum to 7, 4, 2, 5, so z = 2.5, -0.5, -2.5, 0.5 and h takes 0.1 of
  // the negatives; channel 1: 3, 2, 1, 2. Flattened as NCHW: channel 0's map, then channel 1's.
  const std::vector<float> expected{2.5f, -0.05f, -0.25f, 0.5f, 3, 2, 1, 2};
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(h[i], expected[i], 1e-6) << i;
  EXPECT_EQ(s.output(), h);

  // d loss / d h = 1 everywhere: channel 0's d z = [1, 0.1, 0.1, 1] (the slope where z < 0),
  // channel 1's all 1. dW[i][j] = sum over outputs p of dz(p) x(p + (i, j)); db = sum of dz.
  const std::vector<float> ones(8, 1.0f);
  std::vector<float> dw(8), db(2);
  s.backward(ones.data(), {dw.data()}, {db.data()});
  const std::vector<float> dw_expected{2.1f, 1.1f, 0.1f, 2, 3, 2, 1, 2};
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(dw[i], dw_expected[i], 1e-6) << i;
  EXPECT_NEAR(db[0], 2.2f, 1e-6);
  EXPECT_NEAR(db[1], 4.0f, 1e-6);
}

double relative(const torch::Tensor& mine, const torch::Tensor& reference) {
  return ((mine - reference).norm() / reference.norm()).item<double>();
}

torch::Tensor wrap(const float* p, std::vector<std::int64_t> sizes) {
  return torch::from_blob(const_cast<float*>(p), sizes, torch::kFloat32).clone();
}

// Figure 5's three conv layers on a batch of 4 frame stacks: the output, and every weight and
// bias gradient for a random d loss / d output, against LibTorch (TorsoImpl's maths: frames /
// 255, conv + bias, leaky ReLU, flatten of NCHW; autograd for the gradients).
TEST(ConvStack, MatchesLibTorchAtTheThesisSizes) {
  torch::manual_seed(5);
  const std::vector<Shape> shapes{{4, 64, 8, 4, 84}, {64, 64, 4, 2, 20}, {64, 64, 3, 1, 9}};
  const float slope = 0.01f;
  Stack s(shapes, 4, slope);
  EXPECT_EQ(s.output_size(), 64 * 7 * 7);
  const torch::Tensor frames = torch::randint(0, 256, {4, 4, 84, 84}).to(torch::kUInt8);
  std::vector<torch::Tensor> w, b;
  std::vector<const float*> wp, bp;
  for (const Shape& l : shapes) {
    w.push_back((torch::randn({l.out_channels, l.in_channels, l.kernel, l.kernel}) * 0.05)
                    .requires_grad_(true));
    b.push_back((torch::randn({l.out_channels}) * 0.05).requires_grad_(true));
    wp.push_back(w.back().data_ptr<float>());
    bp.push_back(b.back().data_ptr<float>());
  }
  torch::Tensor x = frames.to(torch::kFloat32).div(255.0);
  for (std::size_t i = 0; i < shapes.size(); ++i)
    x = torch::leaky_relu(torch::conv2d(x, w[i], b[i], shapes[i].stride), slope);
  const torch::Tensor reference = x.flatten(1);
  const torch::Tensor mine = wrap(s.forward(frames.data_ptr<std::uint8_t>(), wp, bp), {4, 3136});
  EXPECT_LT(relative(mine, reference.detach()), 1e-6);

  const torch::Tensor d_out = torch::randn({4, 3136});
  reference.backward(d_out);
  std::vector<std::vector<float>> dw, db;
  std::vector<float*> dwp, dbp;
  for (std::size_t i = 0; i < shapes.size(); ++i) {
    dw.emplace_back(static_cast<std::size_t>(w[i].numel()));
    db.emplace_back(static_cast<std::size_t>(b[i].numel()));
  }
  for (std::size_t i = 0; i < shapes.size(); ++i) {
    dwp.push_back(dw[i].data());
    dbp.push_back(db[i].data());
  }
  // Twice, as the two-Adam update calls it once per loss: the same gradients both times.
  for (int call = 0; call < 2; ++call) {
    s.backward(d_out.data_ptr<float>(), dwp, dbp);
    for (std::size_t i = 0; i < shapes.size(); ++i) {
      EXPECT_LT(relative(wrap(dw[i].data(), w[i].sizes().vec()), w[i].grad()), 1e-5)
          << "layer " << i << " weight, call " << call;
      EXPECT_LT(relative(wrap(db[i].data(), b[i].sizes().vec()), b[i].grad()), 1e-5)
          << "layer " << i << " bias, call " << call;
    }
  }
}

TEST(ConvStack, RefusesWhatItCannotRun) {
  EXPECT_THROW(Stack({{1, 2, 2, 1, 3}}, 1, -0.1f), Error);  // h > 0 no longer tells z > 0
  EXPECT_THROW(Stack({}, 1, 0.1f), Error);
  EXPECT_THROW(Stack({{1, 2, 2, 1, 3}}, 0, 0.1f), Error);
  EXPECT_THROW(Stack({{1, 2, 4, 1, 3}}, 1, 0.1f), Error);  // the kernel is larger than the input
  // The second layer does not take the first's output (2 channels of 2x2).
  EXPECT_THROW(Stack({{1, 2, 2, 1, 3}, {3, 2, 1, 1, 2}}, 1, 0.1f), Error);
  EXPECT_THROW(Stack({{1, 2, 2, 1, 3}, {2, 2, 1, 1, 3}}, 1, 0.1f), Error);
  Stack s({{1, 2, 2, 1, 3}}, 1, 0.1f);
  const std::vector<std::uint8_t> frames(9, 0);
  const std::vector<float> w(8, 0), b(2, 0);
  EXPECT_THROW(s.forward(frames.data(), {}, {}), Error);
  EXPECT_THROW(s.forward(frames.data(), {w.data(), w.data()}, {b.data(), b.data()}), Error);
}

}  // namespace
}  // namespace cdacn::nn::conv
