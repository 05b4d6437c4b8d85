#pragma once
// The oneDNN CPU engine and stream the fused learner's primitives run on (nn/dense_onednn.cpp,
// nn/conv_stack.cpp): one engine for the process, one stream per thread, made on first use.
// oneDNN runs on OpenMP's threads, as many as LibTorch sets (run.threads).
#include <dnnl.hpp>

namespace cdacn::nn::onednn {

const dnnl::engine& engine();
dnnl::stream& stream();

}  // namespace cdacn::nn::onednn
