// FNV-1a 64 (core/hash.hpp) against the published test vectors: checkpoints store these
// values, so any change to them would make old checkpoints refuse to resume.
#include <gtest/gtest.h>

#include <string>

#include "core/error.hpp"
#include "core/hash.hpp"
#include "test_util.hpp"

namespace cdacn {
namespace {

TEST(Fnv1a, KnownVectors) {
  EXPECT_EQ(fnv1a(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(fnv1a("a"), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(fnv1a("foobar"), 0x85944171f73967e8ULL);
  EXPECT_EQ(Fnv1a().value(), Fnv1a::kOffsetBasis);
}

TEST(Fnv1a, IncrementalEqualsWhole) {
  const std::string text = "the quick brown fox jumps over the lazy dog";
  for (std::size_t cut = 0; cut <= text.size(); ++cut) {
    Fnv1a h;
    h.update(text.substr(0, cut)).update(text.data() + cut, text.size() - cut);
    EXPECT_EQ(h.value(), fnv1a(text)) << cut;
  }
  EXPECT_NE(fnv1a("ab"), fnv1a("ba"));
}

TEST(Fnv1a, FileHashIsTheHashOfItsBytes) {
  testing::TempDir dir;
  EXPECT_EQ(fnv1a_file(dir.write("empty", "")), fnv1a(""));
  EXPECT_EQ(fnv1a_file(dir.write("a", "a")), 0xaf63dc4c8601ec8cULL);
  // Longer than the read buffer, with every byte value.
  std::string big;
  for (int i = 0; i < 200000; ++i) big += static_cast<char>((i * 131) & 0xff);
  EXPECT_EQ(fnv1a_file(dir.write("big", big)), fnv1a(big));
  try {
    fnv1a_file(dir.file("missing"));
    FAIL() << "expected Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(dir.file("missing")), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cdacn
