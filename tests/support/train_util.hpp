#pragma once
// The short-run config the training tests share: a preset cut down to a few hundred
// iterations. Each test names what it changes (designated initialisers), so its expected values
// read beside the run that makes them; anything left unset keeps the preset's value.
#include <cstdint>
#include <optional>
#include <string>

#include "train/presets.hpp"

namespace cdacn::testing {

struct ShortRun {
  std::int64_t iterations = 600;
  std::int64_t eval_every = 200;
  std::int64_t eval_steps = 50;
  std::int64_t warmup = 64;
  std::optional<std::int64_t> batch_size = std::nullopt;  // the preset's when unset
  std::int64_t eps_decay = 400;
  std::optional<std::int64_t> target_period =
      std::nullopt;  // C; applied only where the preset has C > 0
  std::optional<std::int64_t> random_steps_cap =
      std::nullopt;  // at most this many uniform random steps
  std::optional<std::int64_t> checkpoint_every = std::nullopt;  // the preset's when unset (0: none)
};

inline train::TrainConfig short_run(const ShortRun& s, const std::string& preset = "quick") {
  train::TrainConfig c = train::preset(preset);
  c.run.iterations = s.iterations;
  c.run.eval_every = s.eval_every;
  c.run.eval_steps = s.eval_steps;
  c.replay.warmup = s.warmup;
  if (s.batch_size) c.replay.batch_size = *s.batch_size;
  c.exploration.eps_decay = s.eps_decay;
  if (s.target_period && c.learner.target_period > 0) c.learner.target_period = *s.target_period;
  if (s.random_steps_cap && c.exploration.random_steps > *s.random_steps_cap)
    c.exploration.random_steps = *s.random_steps_cap;
  if (s.checkpoint_every) c.run.checkpoint_every = *s.checkpoint_every;
  return c;
}

}  // namespace cdacn::testing
