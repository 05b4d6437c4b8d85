// CRC-32C (core/crc32c.hpp) against published vectors (RFC 3720 appendix B.4, and the check
// value of "123456789"), and TFRecord's mask of it worked out by hand.
#include <gtest/gtest.h>

#include <string>

#include "core/crc32c.hpp"

namespace cdacn {
namespace {

TEST(Crc32c, Rfc3720Vectors) {
  EXPECT_EQ(crc32c(std::string(32, '\0')), 0x8A9136AAu);
  EXPECT_EQ(crc32c(std::string(32, '\xFF')), 0x62A8AB43u);
  std::string ascending, descending;
  for (int i = 0; i < 32; ++i) {
    ascending += static_cast<char>(i);
    descending += static_cast<char>(31 - i);
  }
  EXPECT_EQ(crc32c(ascending), 0x46DD794Eu);
  EXPECT_EQ(crc32c(descending), 0x113FDB5Cu);
}

TEST(Crc32c, CheckValueAndEmpty) {
  EXPECT_EQ(crc32c("123456789"), 0xE3069283u);
  EXPECT_EQ(crc32c(""), 0u);
  EXPECT_NE(crc32c("12345678"), crc32c("123456789"));
}

// ((crc >> 15) | (crc << 17)) + 0xa282ead8 mod 2^32, by hand: 0 -> the constant;
// 0xFFFFFFFF rotates to itself and wraps; 0xE3069283 rotates to 0x2507C60D.
TEST(Crc32c, MaskedAsTfRecordMasksIt) {
  EXPECT_EQ(masked_crc32c(0), 0xA282EAD8u);
  EXPECT_EQ(masked_crc32c(0xFFFFFFFFu), 0xA282EAD7u);
  EXPECT_EQ(masked_crc32c(0xE3069283u), 0x2507C60Du + 0xA282EAD8u);
  EXPECT_EQ(masked_crc32c(0x00008000u), 0x00000001u + 0xA282EAD8u);  // bit 15 rotates to bit 0
}

}  // namespace
}  // namespace cdacn
