#pragma once
// An environment checker in the spirit of Gymnasium's check_env: drives an environment with
// random (and deliberately out-of-range) actions and throws Error at the first violation of
// its contract: observation outside the spec's bounds or not finite, non-finite reward or
// physical state, wrong render sizes, reset(seed) not reproducible, stepping a finished
// episode not refused, a truncation that ignores the time limit.
#include <cstdint>

#include "env/env.hpp"

namespace cdacn::env {

struct CheckOptions {
  std::int64_t steps = 100'000;
  std::uint64_t seed = 0;
  std::int64_t render_every = 0;  // render the 84x84 frame every this many steps (0: never)
};

struct CheckReport {
  std::int64_t steps = 0;
  std::int64_t episodes = 0;  // finished episodes (terminated or truncated)
  std::int64_t terminations = 0;
  double min_reward = 0, max_reward = 0;
};

CheckReport check_env(Env& env, const CheckOptions& options = {});

}  // namespace cdacn::env
