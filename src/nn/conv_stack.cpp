#include "nn/conv_stack.hpp"

#include <string>
#include <unordered_map>

#include <dnnl.hpp>

#include "core/error.hpp"
#include "nn/onednn.hpp"

namespace cdacn::nn::conv {

namespace {

using dnnl::algorithm;
using dnnl::memory;
using dnnl::prop_kind;
using tag = memory::format_tag;
constexpr auto f32 = memory::data_type::f32;

memory::desc activations(std::int64_t rows, std::int64_t channels, std::int64_t size) {
  return memory::desc({rows, channels, size, size}, f32, tag::nhwc);
}

void run(const dnnl::primitive& p, const std::unordered_map<int, memory>& args) {
  p.execute(onednn::stream(), args);
}

// One convolution + leaky ReLU, its primitives and its buffers.
struct Layer {
  Shape shape;
  dnnl::convolution_forward::primitive_desc forward_pd;
  dnnl::convolution_backward_data::primitive_desc data_pd;  // not for the first layer
  dnnl::convolution_backward_weights::primitive_desc weights_pd;
  dnnl::convolution_forward forward;
  dnnl::convolution_backward_data backward_data;
  dnnl::convolution_backward_weights backward_weights;
  dnnl::eltwise_backward leaky_backward;  // d *= leaky'(z), read from h, in place
  memory user_weight, user_bias, user_d_weight, user_d_bias;  // LibTorch's tensors (OIHW, x)
  memory weight, data_weight, d_weight;                       // in the primitives' layouts
  memory output, d_output;  // h and d loss / d h (then d loss / d z), NHWC
  dnnl::reorder to_forward, to_data, from_d_weight;
};

}  // namespace

struct Stack::Impl {
  std::int64_t rows = 0;
  float slope = 0;
  std::vector<Layer> layers;
  memory input;             // frames / 255, NHWC
  std::vector<float> flat;  // the last output, NCHW-flattened
  bool data_weights_current = false;
};

Stack::Stack(std::vector<Shape> shapes, std::int64_t rows, float slope)
    : impl_(std::make_unique<Impl>()) {
  if (!(slope >= 0)) throw Error("conv stack: the leaky ReLU slope must be >= 0");
  if (shapes.empty() || rows < 1) throw Error("conv stack: no layers or no rows");
  const auto& e = onednn::engine();
  impl_->rows = rows;
  impl_->slope = slope;
  for (std::size_t i = 0; i < shapes.size(); ++i) {
    const Shape& s = shapes[i];
    if (s.kernel < 1 || s.stride < 1 || s.in_size < s.kernel || s.in_channels < 1 ||
        s.out_channels < 1)
      throw Error("conv stack: layer " + std::to_string(i) + " does not fit its input");
    if (i > 0 &&
        (s.in_channels != shapes[i - 1].out_channels || s.in_size != shapes[i - 1].out_size()))
      throw Error("conv stack: layer " + std::to_string(i) + " does not take its input's shape");
    const memory::dims stride{s.stride, s.stride}, pad{0, 0};
    const auto src = activations(rows, s.in_channels, s.in_size);
    const auto dst = activations(rows, s.out_channels, s.out_size());
    const memory::desc any_weight({s.out_channels, s.in_channels, s.kernel, s.kernel}, f32,
                                  tag::any);
    const memory::desc user_weight({s.out_channels, s.in_channels, s.kernel, s.kernel}, f32,
                                   tag::oihw);
    const memory::desc bias({s.out_channels}, f32, tag::x);
    dnnl::post_ops leaky;
    leaky.append_eltwise(1.0f, algorithm::eltwise_relu, slope, 0.0f);
    dnnl::primitive_attr attr;
    attr.set_post_ops(leaky);
    Layer l;
    l.shape = s;
    l.forward_pd = {{prop_kind::forward_training, algorithm::convolution_direct, src, any_weight,
                     bias, dst, stride, pad, pad},
                    attr,
                    e};
    l.weights_pd = {{algorithm::convolution_direct, src, any_weight, bias, dst, stride, pad, pad},
                    e,
                    l.forward_pd};
    l.forward = dnnl::convolution_forward(l.forward_pd);
    // The leaky ReLU's backward from its output: d * (h > 0 ? 1 : slope), as ATen's from z.
    const dnnl::eltwise_forward::primitive_desc leaky_hint(
        {prop_kind::forward_training, algorithm::eltwise_relu_use_dst_for_bwd, dst, slope, 0.0f},
        e);
    l.leaky_backward = dnnl::eltwise_backward(dnnl::eltwise_backward::primitive_desc(
        {algorithm::eltwise_relu_use_dst_for_bwd, dst, dst, slope, 0.0f}, e, leaky_hint));
    l.backward_weights = dnnl::convolution_backward_weights(l.weights_pd);
    l.user_weight = memory(user_weight, e, nullptr);
    l.user_bias = memory(bias, e, nullptr);
    l.user_d_weight = memory(user_weight, e, nullptr);
    l.user_d_bias = memory(bias, e, nullptr);
    l.weight = memory(l.forward_pd.weights_desc(), e);
    l.d_weight = memory(l.weights_pd.diff_weights_desc(), e);
    l.output = memory(dst, e);
    l.d_output = memory(dst, e);
    l.to_forward = dnnl::reorder(l.user_weight, l.weight);
    l.from_d_weight = dnnl::reorder(l.d_weight, l.user_d_weight);
    if (i > 0) {
      l.data_pd = {
          {algorithm::convolution_direct, src, any_weight, dst, stride, pad, pad}, e, l.forward_pd};
      l.backward_data = dnnl::convolution_backward_data(l.data_pd);
      l.data_weight = memory(l.data_pd.weights_desc(), e);
      l.to_data = dnnl::reorder(l.user_weight, l.data_weight);
    }
    impl_->layers.push_back(std::move(l));
  }
  const Shape& first = shapes.front();
  impl_->input = memory(activations(rows, first.in_channels, first.in_size), e);
  impl_->flat.assign(static_cast<std::size_t>(rows * output_size()), 0.0f);
}

Stack::~Stack() = default;

std::int64_t Stack::rows() const { return impl_->rows; }

const float* Stack::output() const { return impl_->flat.data(); }

std::int64_t Stack::output_size() const {
  const Shape& s = impl_->layers.back().shape;
  return s.out_channels * s.out_size() * s.out_size();
}

namespace {

// NCHW [rows, C, S, S] <-> NHWC, one sample per iteration.
template <class From, class To, class F>
void permute(const From* from, To* to, std::int64_t rows, std::int64_t channels, std::int64_t size,
             bool to_nhwc, F convert) {
  const std::int64_t plane = size * size, sample = channels * plane;
#pragma omp parallel for
  for (std::int64_t n = 0; n < rows; ++n)
    for (std::int64_t c = 0; c < channels; ++c)
      for (std::int64_t p = 0; p < plane; ++p) {
        const std::int64_t nchw = n * sample + c * plane + p, nhwc = n * sample + p * channels + c;
        if (to_nhwc)
          to[nhwc] = convert(from[nchw]);
        else
          to[nchw] = convert(from[nhwc]);
      }
}

float* data(const memory& m) { return static_cast<float*>(m.get_data_handle()); }

}  // namespace

const float* Stack::forward(const std::uint8_t* frames, const std::vector<const float*>& weights,
                            const std::vector<const float*>& biases) {
  Impl& s = *impl_;
  if (weights.size() != s.layers.size() || biases.size() != s.layers.size())
    throw Error("conv stack: one weight and one bias per layer");
  const Shape& first = s.layers.front().shape;
  // TorsoImpl::forward: x.to(float).div(255).
  permute(frames, data(s.input), s.rows, first.in_channels, first.in_size, true,
          [](std::uint8_t x) { return static_cast<float>(x) / 255.0f; });
  memory* x = &s.input;
  for (std::size_t i = 0; i < s.layers.size(); ++i) {
    Layer& l = s.layers[i];
    l.user_weight.set_data_handle(const_cast<float*>(weights[i]));
    l.user_bias.set_data_handle(const_cast<float*>(biases[i]));
    l.to_forward.execute(onednn::stream(), l.user_weight, l.weight);
    run(l.forward, {{DNNL_ARG_SRC, *x},
                    {DNNL_ARG_WEIGHTS, l.weight},
                    {DNNL_ARG_BIAS, l.user_bias},
                    {DNNL_ARG_DST, l.output}});
    x = &l.output;
  }
  onednn::stream().wait();
  s.data_weights_current = false;
  const Shape& last = s.layers.back().shape;
  permute(data(*x), s.flat.data(), s.rows, last.out_channels, last.out_size(), false,
          [](float v) { return v; });
  return s.flat.data();
}

void Stack::backward(const float* d_output, const std::vector<float*>& d_weights,
                     const std::vector<float*>& d_biases) {
  Impl& s = *impl_;
  if (d_weights.size() != s.layers.size() || d_biases.size() != s.layers.size())
    throw Error("conv stack: one weight and one bias gradient per layer");
  auto& stream = onednn::stream();
  if (!s.data_weights_current) {  // the weights of the last forward(), in backward-data's layout
    for (std::size_t i = 1; i < s.layers.size(); ++i)
      s.layers[i].to_data.execute(stream, s.layers[i].user_weight, s.layers[i].data_weight);
    s.data_weights_current = true;
  }
  const Shape& last = s.layers.back().shape;
  permute(d_output, data(s.layers.back().d_output), s.rows, last.out_channels, last.out_size(),
          true, [](float v) { return v; });
  for (std::size_t i = s.layers.size(); i-- > 0;) {
    Layer& l = s.layers[i];
    // d loss / d z = d loss / d h * leaky'(z), leaky'(z) read from h (same sign as z).
    run(l.leaky_backward, {{DNNL_ARG_DST, l.output},
                           {DNNL_ARG_DIFF_DST, l.d_output},
                           {DNNL_ARG_DIFF_SRC, l.d_output}});
    l.user_d_weight.set_data_handle(d_weights[i]);
    l.user_d_bias.set_data_handle(d_biases[i]);
    run(l.backward_weights, {{DNNL_ARG_SRC, i == 0 ? s.input : s.layers[i - 1].output},
                             {DNNL_ARG_DIFF_DST, l.d_output},
                             {DNNL_ARG_DIFF_WEIGHTS, l.d_weight},
                             {DNNL_ARG_DIFF_BIAS, l.user_d_bias}});
    l.from_d_weight.execute(stream, l.d_weight, l.user_d_weight);
    if (i > 0)
      run(l.backward_data, {{DNNL_ARG_DIFF_DST, l.d_output},
                            {DNNL_ARG_WEIGHTS, l.data_weight},
                            {DNNL_ARG_DIFF_SRC, s.layers[i - 1].d_output}});
  }
  stream.wait();
}

}  // namespace cdacn::nn::conv
