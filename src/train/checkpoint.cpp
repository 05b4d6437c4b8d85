#include "train/checkpoint.hpp"

#include <fstream>

#include <nlohmann/json.hpp>

#include "core/error.hpp"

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
  {
    std::ofstream os(tmp / kManifest);
    os << manifest.dump(1) << '\n';
    if (!os) throw Error("cannot write checkpoint manifest in " + tmp.string());
  }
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

}  // namespace cdacn::train
