#include "train/checkpoint.hpp"

#include <fstream>

#include <nlohmann/json.hpp>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/file_io.hpp"
#include "core/hash.hpp"

namespace cdacn::train {

namespace fs = std::filesystem;

namespace {
const char* const kManifest = "manifest.json";
const char* const kFormat = "cdacn-checkpoint";
// Version 1 recorded sizes; version 2 adds each file's SHA-256. Version 1 checkpoints, written
// before the checksums, are still resumed, checked by size only (docs/training.md).
constexpr int kVersion = 2;

fs::path current(const fs::path& run) { return run / "checkpoint"; }
fs::path building(const fs::path& run) { return run / "checkpoint.tmp"; }
fs::path previous(const fs::path& run) { return run / "checkpoint.old"; }

nlohmann::json read_manifest(const fs::path& manifest) {
  std::ifstream is(manifest);
  if (!is)
    throw Error("checkpoint " + manifest.parent_path().string() +
                " is incomplete (no manifest.json)");
  try {
    return nlohmann::json::parse(is);
  } catch (const nlohmann::json::exception&) {
    throw Error("checkpoint " + manifest.string() + " is corrupt (not JSON)");
  }
}

void validate(const fs::path& dir) {
  const fs::path manifest = dir / kManifest;
  const nlohmann::json j = read_manifest(manifest);
  if (!j.is_object() || !j.contains("format") || j["format"] != kFormat || !j.contains("files") ||
      !j["files"].is_object())
    throw Error("checkpoint " + manifest.string() + " is not a cdacn checkpoint manifest");
  const auto version =
      j.value("version", nlohmann::json()).is_number_integer() ? j["version"].get<int>() : 0;
  if (version != 1 && version != kVersion)
    throw Error("checkpoint " + manifest.string() + " has an unsupported version");
  // Never downgraded: a version 1 manifest (sizes only) over a progress.json that records the
  // logs' SHA-256, which only writers of version 2 do, was rewritten, and would skip every
  // checksum of this run's checkpoint.
  if (version == 1) {
    std::ifstream progress(dir / "progress.json");
    const auto p = nlohmann::json::parse(progress, nullptr, false);
    if (p.is_object() && p.contains("files_sha256"))
      throw Error("checkpoint " + manifest.string() +
                  " says version 1 (sizes only), but the checkpoint was written with version 2 "
                  "checksums: the manifest was rewritten; refusing to skip its checks");
  }
  for (const char* required : kCheckpointFiles)
    if (!j["files"].contains(required))
      throw Error("checkpoint " + manifest.string() + " does not list " + required);
  for (const auto& [name, entry] : j["files"].items()) {
    if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..")
      throw Error("checkpoint " + manifest.string() + " names a file outside the checkpoint");
    const nlohmann::json size = version == 1 ? entry : entry.value("bytes", nlohmann::json());
    const fs::path file = dir / name;
    std::error_code ec;
    const auto actual = fs::file_size(file, ec);
    if (ec) throw Error("checkpoint " + dir.string() + " is missing " + name);
    if (!size.is_number_unsigned() || actual != size.get<std::uintmax_t>())
      throw Error("checkpoint file " + file.string() + " is truncated or corrupt (" +
                  std::to_string(actual) + " bytes, manifest says " + size.dump() + ")");
    if (version == 1) continue;
    const nlohmann::json sum = entry.value("sha256", nlohmann::json());
    if (!sum.is_string() || sha256_file(file) != sum.get<std::string>())
      throw Error("checkpoint file " + file.string() +
                  " does not match its SHA-256 in manifest.json: corrupt or replaced");
  }
}

// Builds the checkpoint in `tmp`; everything in it is synced before the manifest is written.
void build(const fs::path& tmp, const std::function<void(const fs::path&)>& fill) {
  std::error_code ec;
  fs::remove_all(tmp, ec);
  if (ec) throw Error("cannot remove " + tmp.string() + ": " + ec.message());
  fs::create_directories(tmp, ec);
  if (ec) throw Error("cannot create " + tmp.string() + ": " + ec.message());
  fill(tmp);  // each file through write_file_atomically: written, checked and fsynced
  nlohmann::json files = nlohmann::json::object();
  for (const auto& entry : fs::directory_iterator(tmp))
    files[entry.path().filename().string()] = {
        {"bytes", static_cast<std::uintmax_t>(entry.file_size())},
        {"sha256", sha256_file(entry.path())}};
  const nlohmann::json manifest = {{"format", kFormat}, {"version", kVersion}, {"files", files}};
  // Written last and atomically (core/atomic_file.hpp): a manifest present is a manifest
  // complete, and it is what makes the directory a checkpoint.
  write_file_atomically(tmp / kManifest, manifest.dump(1) + "\n");
}
}  // namespace

void write_checkpoint(const fs::path& run, const std::function<void(const fs::path&)>& fill) {
  const fs::path tmp = building(run);
  try {
    build(tmp, fill);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);  // the previous checkpoint stays as it was
    throw;
  }
  // Swap: checkpoint -> checkpoint.old, checkpoint.tmp -> checkpoint, then drop the old one,
  // only after the new one is in place and the directory entry is on disk.
  fs::remove_all(previous(run));
  if (fs::exists(current(run))) fs::rename(current(run), previous(run));
  fs::rename(tmp, current(run));
  sync_directory(run);
  fs::remove_all(previous(run));
}

std::optional<fs::path> find_checkpoint(const fs::path& run) {
  for (const fs::path& dir : {current(run), previous(run)}) {
    if (!fs::is_directory(dir)) continue;
    validate(dir);
    return dir;
  }
  return std::nullopt;
}

void remove_checkpoints(const fs::path& run) {
  for (const fs::path& dir : {current(run), previous(run), building(run)}) fs::remove_all(dir);
}

void save_learner_state(agent::Learner& learner, const fs::path& file) {
  torch::serialize::OutputArchive archive, online, target, actor_opt, critic_opt;
  learner.online()->save(online);
  learner.target()->save(target);
  learner.actor_optimizer().save(actor_opt);
  learner.critic_optimizer().save(critic_opt);
  archive.write("online", online);
  archive.write("target", target);
  archive.write("actor_optimizer", actor_opt);
  archive.write("critic_optimizer", critic_opt);
  // Through the checked atomic write: LibTorch's own file writer aborts the process from a
  // destructor when the disk is full.
  write_file_atomically(file, [&](std::ostream& os) { archive.save_to(os); });
}

void load_learner_state(agent::Learner& learner, const fs::path& file) {
  try {
    torch::serialize::InputArchive archive, online, target, actor_opt, critic_opt;
    archive.load_from(file.string());
    archive.read("online", online);
    archive.read("target", target);
    archive.read("actor_optimizer", actor_opt);
    archive.read("critic_optimizer", critic_opt);
    learner.online()->load(online);
    learner.target()->load(target);
    learner.actor_optimizer().load(actor_opt);
    learner.critic_optimizer().load(critic_opt);
  } catch (const c10::Error& e) {
    const std::string what = e.what_without_backtrace();
    throw Error("cannot load " + file.string() + ": " + what.substr(0, what.find('\n')));
  }
}

std::uint64_t file_fingerprint(const std::string& path) { return fnv1a_file(path); }

}  // namespace cdacn::train
