#include "train/checkpoint.hpp"

#include <fstream>

#include <nlohmann/json.hpp>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/hash.hpp"

namespace cdacn::train {

namespace fs = std::filesystem;

namespace {
const char* const kManifest = "manifest.json";
const char* const kFormat = "cdacn-checkpoint";
constexpr int kVersion = 1;

fs::path current(const fs::path& run) { return run / "checkpoint"; }
fs::path building(const fs::path& run) { return run / "checkpoint.tmp"; }
fs::path previous(const fs::path& run) { return run / "checkpoint.old"; }

void validate(const fs::path& dir) {
  const fs::path manifest = dir / kManifest;
  std::ifstream is(manifest);
  if (!is) throw Error("checkpoint " + dir.string() + " is incomplete (no manifest.json)");
  nlohmann::json j;
  try {
    is >> j;
  } catch (const nlohmann::json::exception&) {
    throw Error("checkpoint " + manifest.string() + " is corrupt (not JSON)");
  }
  if (!j.is_object() || j.value("format", "") != kFormat || !j.contains("files") ||
      !j["files"].is_object())
    throw Error("checkpoint " + manifest.string() + " is not a cdacn checkpoint manifest");
  if (j.value("version", 0) != kVersion)
    throw Error("checkpoint " + manifest.string() + " has an unsupported version");
  for (const auto& [name, size] : j["files"].items()) {
    std::error_code ec;
    const auto actual = fs::file_size(dir / name, ec);
    if (ec) throw Error("checkpoint " + dir.string() + " is missing " + name);
    if (!size.is_number_unsigned() || actual != size.get<std::uintmax_t>())
      throw Error("checkpoint file " + (dir / name).string() + " is truncated or corrupt (" +
                  std::to_string(actual) + " bytes, manifest says " + size.dump() + ")");
  }
}
}  // namespace

void write_checkpoint(const fs::path& run, const std::function<void(const fs::path&)>& fill) {
  const fs::path tmp = building(run);
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  fill(tmp);
  nlohmann::json files = nlohmann::json::object();
  for (const auto& entry : fs::directory_iterator(tmp))
    files[entry.path().filename().string()] = static_cast<std::uintmax_t>(entry.file_size());
  const nlohmann::json manifest = {{"format", kFormat}, {"version", kVersion}, {"files", files}};
  // Written last and atomically (core/atomic_file.hpp): a manifest present is a manifest
  // complete, and it is what makes the directory a checkpoint.
  write_file_atomically(tmp / kManifest, manifest.dump(1) + "\n");
  // Swap: checkpoint -> checkpoint.old, checkpoint.tmp -> checkpoint, drop the old one.
  fs::remove_all(previous(run));
  if (fs::exists(current(run))) fs::rename(current(run), previous(run));
  fs::rename(tmp, current(run));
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
  archive.save_to(file.string());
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
