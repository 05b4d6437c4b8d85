#pragma once
// How Algorithm 2 uses its replay memory (thesis section VII; docs/replay.md): how much it
// holds, how much must be in it before the first update, how many transitions each update
// samples, and which share of them comes from a teacher's demonstrations (docs/teachers.md).
#include <cstdint>

namespace cdacn::agent {

struct ReplayConfig {
  std::int64_t capacity = 100'000;  // transitions kept (the oldest are overwritten)
  std::int64_t batch_size = 32;     // b, transitions per update
  std::int64_t warmup = 32;         // transitions in replay before the first update
  double demo_fraction = 0;  // share of each minibatch from the demonstrations (0: prefill only)
};

}  // namespace cdacn::agent
