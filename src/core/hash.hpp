#pragma once
// FNV-1a 64 (Fowler-Noll-Vo), the one byte hash of the project: a resumed run compares the
// fingerprint of its demonstrations file with the one its checkpoint stored (docs/training.md,
// "Checkpoints and resume"), so the values must never change. Not cryptographic: it tells
// "same file" from "edited file", nothing more.
#include <cstddef>
#include <cstdint>
#include <filesystem>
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

}  // namespace cdacn
