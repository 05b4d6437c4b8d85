#pragma once
// CRC-32C (Castagnoli; RFC 3720 appendix B.4), the checksum of TFRecord framing, which
// TensorBoard's event files use (train/tensorboard.hpp): reflected polynomial 0x82F63B78,
// initial value and final xor 0xFFFFFFFF. A table-driven software version: the event file
// gets a few hundred bytes per evaluation, so speed does not matter.
#include <cstdint>
#include <string_view>

namespace cdacn {

// CRC-32C of `bytes`. crc32c("123456789") == 0xE3069283.
std::uint32_t crc32c(std::string_view bytes);

// TFRecord's masked CRC: ((crc >> 15) | (crc << 17)) + 0xa282ead8, all mod 2^32 (a CRC of
// data that holds CRCs is then not trivially related to them).
std::uint32_t masked_crc32c(std::uint32_t crc);

}  // namespace cdacn
