#include "nn/onednn.hpp"

namespace cdacn::nn::onednn {

const dnnl::engine& engine() {
  thread_local const dnnl::engine e(dnnl::engine::kind::cpu, 0);
  return e;
}

dnnl::stream& stream() {
  thread_local dnnl::stream s(engine());
  return s;
}

}  // namespace cdacn::nn::onednn
