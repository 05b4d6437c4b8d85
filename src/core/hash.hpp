#pragma once
// Two hashes. SHA-256 (OpenSSL's) is what proves a checkpoint file or a model.pt is the file
// that was written (docs/training.md, "What a checkpoint guarantees"): any flipped byte,
// truncation or swapped-in file changes it. FNV-1a 64 (Fowler-Noll-Vo), the one byte hash of the
// project: a resumed run compares the fingerprint of its demonstrations file with the one its
// checkpoint stored (docs/training.md, "Checkpoints and resume"), so the values must never change.
// Not cryptographic: it tells "same file" from "edited file", nothing more.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>

namespace cdacn {

class Fnv1a {
 public:
  static constexpr std::uint64_t kOffsetBasis = 0xcbf29ce484222325ULL;
  static constexpr std::uint64_t kPrime = 0x100000001b3ULL;

  // Feeds bytes in order; update(a) then update(b) equals update(a + b).
  Fnv1a& update(const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) h_ = (h_ ^ p[i]) * kPrime;
    return *this;
  }
  Fnv1a& update(std::string_view bytes) { return update(bytes.data(), bytes.size()); }
  std::uint64_t value() const { return h_; }

 private:
  std::uint64_t h_ = kOffsetBasis;
};

// FNV-1a 64 of `bytes`.
inline std::uint64_t fnv1a(std::string_view bytes) { return Fnv1a().update(bytes).value(); }

// FNV-1a 64 of a file's bytes. Error "cannot read <path>" if it cannot be opened or read.
std::uint64_t fnv1a_file(const std::filesystem::path& path);

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  Sha256& update(const void* data, std::size_t n);
  Sha256& update(std::string_view bytes) { return update(bytes.data(), bytes.size()); }
  // The digest as 64 lowercase hex digits (what sha256sum prints). Once: no update after.
  std::string hex();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

inline std::string sha256_hex(std::string_view bytes) { return Sha256().update(bytes).hex(); }

// SHA-256 of a file's bytes as hex. Error "cannot read <path>" if it cannot be read.
std::string sha256_file(const std::filesystem::path& path);

// The sidecar "<file>.sha256" holds "<hex>  <file name>\n", the line sha256sum writes, so
// `sha256sum -c model.pt.sha256` checks it too.
std::filesystem::path checksum_sidecar(const std::filesystem::path& file);
std::string sidecar_line(const std::string& hex, const std::filesystem::path& file);
// Checks `file` against its sidecar. Error naming the file when the sidecar is missing,
// malformed or names another digest ("... does not match its checksum ...: corrupt or
// replaced").
void verify_sidecar(const std::filesystem::path& file);

}  // namespace cdacn
