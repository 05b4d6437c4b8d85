#pragma once
// TOML configs (docs/training.md, its opening section): a user's file over a preset, which may
// hold any subset of the keys, and a config that cdacn recorded (a run's config.toml, a
// checkpoint's copy), which must hold every key but those added after it was written (the keys
// with a legacy value, legacy_values()).
#include <string>

#include "train/train_config.hpp"

namespace cdacn::train {

// Reads a TOML file on top of `base`; Error naming the file (and line) on any problem: missing,
// a directory or anything but a regular file, unreadable, malformed, unknown table or key, a
// value whose TOML type is not its key's (an integer key needs an integer, a real key an
// integer or a float, a boolean key a boolean, the others a string; [env] keys by the type of
// the environment's setting), an out-of-range value. The file may hold any subset of the keys.
void load_toml(TrainConfig& base, const std::string& path);
// The same for TOML text (a checkpoint's copy of its config); `name` stands for the path.
void load_toml_text(TrainConfig& base, const std::string& text, const std::string& name);
// A config that cdacn recorded (file or text): load_toml over the defaults, with
// legacy_values() for the keys it lacks. It must hold every other key to_toml() writes, [env]
// settings included: Error "config NAME is empty (not a recorded run configuration)", or one
// naming the first missing key.
TrainConfig load_recorded_config(const std::string& path);
TrainConfig load_recorded_config_text(const std::string& text, const std::string& name);

}  // namespace cdacn::train
