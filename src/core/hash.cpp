#include "core/hash.hpp"

#include <openssl/evp.h>

#include <fstream>
#include <sstream>

#include "core/error.hpp"

namespace cdacn {

namespace {
// Reads a file in blocks, giving each to `f`. Error "cannot read <path>".
template <class F>
void for_each_block(const std::filesystem::path& path, F&& f) {
  std::ifstream is(path, std::ios::binary);
  if (!is) throw Error("cannot read " + path.string());
  std::string buf(1 << 20, '\0');
  while (is.read(buf.data(), static_cast<std::streamsize>(buf.size())) || is.gcount() > 0)
    f(buf.data(), static_cast<std::size_t>(is.gcount()));
  if (is.bad()) throw Error("cannot read " + path.string());
}
}  // namespace

std::uint64_t fnv1a_file(const std::filesystem::path& path) {
  Fnv1a h;
  for_each_block(path, [&](const char* p, std::size_t n) { h.update(p, n); });
  return h.value();
}

struct Sha256::State {
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  ~State() { EVP_MD_CTX_free(ctx); }
};

Sha256::Sha256() : state_(std::make_unique<State>()) {
  if (!state_->ctx || EVP_DigestInit_ex(state_->ctx, EVP_sha256(), nullptr) != 1)
    throw Error("SHA-256 is not available (OpenSSL)");
}
Sha256::~Sha256() = default;

Sha256& Sha256::update(const void* data, std::size_t n) {
  if (EVP_DigestUpdate(state_->ctx, data, n) != 1) throw Error("SHA-256 update failed");
  return *this;
}

std::string Sha256::hex() {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  if (EVP_DigestFinal_ex(state_->ctx, md, &len) != 1) throw Error("SHA-256 final failed");
  static const char* const digits = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out += digits[md[i] >> 4];
    out += digits[md[i] & 15];
  }
  return out;
}

std::string sha256_file(const std::filesystem::path& path) {
  Sha256 h;
  for_each_block(path, [&](const char* p, std::size_t n) { h.update(p, n); });
  return h.hex();
}

std::filesystem::path checksum_sidecar(const std::filesystem::path& file) {
  return file.string() + ".sha256";
}

std::string sidecar_line(const std::string& hex, const std::filesystem::path& file) {
  return hex + "  " + file.filename().string() + "\n";
}

void verify_sidecar(const std::filesystem::path& file) {
  const auto sidecar = checksum_sidecar(file);
  std::ifstream is(sidecar);
  if (!is)
    throw Error(file.string() + " has no checksum file " + sidecar.string() +
                " (written before cdacn checked models? if you trust the file: sha256sum " +
                file.filename().string() + " > " + sidecar.filename().string() + ")");
  std::string hex, name;
  is >> hex >> name;
  if (hex.size() != 64 || hex.find_first_not_of("0123456789abcdef") != std::string::npos ||
      name != file.filename().string())
    throw Error(sidecar.string() + " is not a checksum line for " + file.filename().string());
  if (sha256_file(file) != hex)
    throw Error(file.string() + " does not match its checksum in " + sidecar.string() +
                ": the file is corrupt or was replaced");
}

}  // namespace cdacn
