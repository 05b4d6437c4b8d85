#pragma once
// CPU autocast to bfloat16 for a scope (what `with torch.autocast("cpu")` does in Python), for
// Precision::BF16: LibTorch's update (agent/libtorch_learner.cpp) and acting
// (agent/learner.cpp). Does nothing when off.
#include <ATen/autocast_mode.h>

namespace cdacn::agent {

class Bf16Autocast {
 public:
  explicit Bf16Autocast(bool on) : on_(on) {
    if (!on_) return;
    was_enabled_ = at::autocast::is_cpu_enabled();
    at::autocast::set_cpu_enabled(true);
    at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
    at::autocast::increment_nesting();
  }
  ~Bf16Autocast() {
    if (!on_) return;
    if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
    at::autocast::set_cpu_enabled(was_enabled_);
  }
  Bf16Autocast(const Bf16Autocast&) = delete;
  Bf16Autocast& operator=(const Bf16Autocast&) = delete;

 private:
  bool on_, was_enabled_ = false;
};

}  // namespace cdacn::agent
