#pragma once
// Where a run's checkpoint lives and how it is swapped in atomically (docs/training.md,
// "Checkpoints and resume"). A checkpoint is a directory RUN/checkpoint/ of files written by
// the trainer (state.pt: networks, optimisers; replay.bin: replay memory; progress.json:
// counters, RNG states, the current episode) plus a manifest.json, written last, that lists
// every file with its size and SHA-256, verified before anything is loaded. It is built in
// RUN/checkpoint.tmp/ and then renamed into place, so RUN/checkpoint is always either the previous
// complete checkpoint or the new complete one; a kill at any moment leaves one of them (or
// RUN/checkpoint.old during the swap, which find_checkpoint also accepts).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "agent/learner.hpp"

namespace cdacn::train {

// The files every checkpoint has (beside manifest.json).
inline constexpr const char* kCheckpointFiles[] = {"state.pt", "replay.bin", "progress.json"};

// Builds a checkpoint: `fill` writes its files into the directory it is given. If anything
// fails (a full disk), the partial checkpoint is removed, the previous one is left as it was,
// and the Error propagates.
void write_checkpoint(const std::filesystem::path& run_dir,
                      const std::function<void(const std::filesystem::path&)>& fill);

// The latest complete checkpoint directory of a run, or nullopt if the run has none. Error if
// one exists but its manifest is missing, malformed or does not match the files (a size or a
// SHA-256 differs: truncated, corrupt or swapped in).
std::optional<std::filesystem::path> find_checkpoint(const std::filesystem::path& run_dir);

// Removes every checkpoint directory of a run (after it finished: model.pt is what stays).
void remove_checkpoints(const std::filesystem::path& run_dir);

// The learner's online and target networks and both optimisers' states, in one LibTorch
// archive. Loading needs a learner of the same architecture: Error naming the file otherwise,
// or for a corrupt file.
void save_learner_state(agent::Learner& learner, const std::filesystem::path& file);
void load_learner_state(agent::Learner& learner, const std::filesystem::path& file);

// FNV-1a 64 of a file's bytes (core/hash.hpp): a resumed run must read the same
// demonstrations file. Stored in checkpoints, so the value must never change.
std::uint64_t file_fingerprint(const std::string& path);

}  // namespace cdacn::train
