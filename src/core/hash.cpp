#include "core/hash.hpp"

#include <fstream>

#include "core/error.hpp"

namespace cdacn {

std::uint64_t fnv1a_file(const std::filesystem::path& path) {
  std::ifstream is(path, std::ios::binary);
  if (!is) throw Error("cannot read " + path.string());
  Fnv1a h;
  char buf[1 << 16];
  while (is.read(buf, sizeof buf) || is.gcount() > 0)
    h.update(buf, static_cast<std::size_t>(is.gcount()));
  if (is.bad()) throw Error("cannot read " + path.string());
  return h.value();
}

}  // namespace cdacn
