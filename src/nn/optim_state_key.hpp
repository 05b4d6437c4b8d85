#pragma once
// The key under which a LibTorch optimizer keeps a parameter's state (Adam's moments and step):
// the parameter's TensorImpl, as its address printed to a string in LibTorch 1.x (Debian's
// 1.13) and as the pointer itself in 2.x. One function, so code and tests build against either.
#include <sstream>
#include <string>
#include <type_traits>

#include <torch/torch.h>

namespace cdacn::nn {

template <class Optimizer>
auto optim_state_key(const Optimizer& opt, const torch::Tensor& p) {
  using Key = typename std::decay_t<decltype(opt.state())>::key_type;
  if constexpr (std::is_same_v<Key, std::string>) {
    std::ostringstream key;
    key << p.unsafeGetTensorImpl();  // what 1.x's c10::guts::to_string does
    return key.str();
  } else {
    return Key(p.unsafeGetTensorImpl());
  }
}

}  // namespace cdacn::nn
