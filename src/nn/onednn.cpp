#include "nn/onednn.hpp"

namespace cdacn::nn::onednn {

const dnnl::engine& engine() {
  // One for the process: memory objects and primitives made on it may run on any thread's
  // stream (oneDNN engines are thread-safe; a stream is not shared between threads).
  static const dnnl::engine e(dnnl::engine::kind::cpu, 0);
  return e;
}

dnnl::stream& stream() {
  thread_local dnnl::stream s(engine());
  return s;
}

}  // namespace cdacn::nn::onednn
