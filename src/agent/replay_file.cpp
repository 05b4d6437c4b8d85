#include "agent/replay_file.hpp"

#include <cstring>
#include <string>

#include "core/error.hpp"

namespace cdacn::agent::replay_file {

namespace {
constexpr char kMagic[8] = {'C', 'D', 'A', 'C', 'N', 'R', 'P', 'M'};
constexpr std::uint32_t kVersion = 1;
constexpr std::uint32_t kByteOrder =
    0x01020304;  // native order; another machine's reads 0x04030201
}  // namespace

const char* element_name(std::uint32_t code) {
  return code == 1 ? "uint8" : code == 2 ? "float32" : "unknown";
}

void Checksum::update(const void* data, std::size_t n) {
  auto mix = [this](std::uint64_t w) {
    h_ = (h_ ^ w) * Fnv1a::kPrime;
    h_ ^= h_ >> 29;
  };
  const auto* p = static_cast<const unsigned char*>(data);
  for (; n >= 8; n -= 8, p += 8) {
    std::uint64_t w;
    std::memcpy(&w, p, 8);
    mix(w);
  }
  if (n > 0) {
    std::uint64_t w = 0;
    std::memcpy(&w, p, n);
    mix(w ^ (static_cast<std::uint64_t>(n) << 56));  // the length tells "ab" from "ab\0"
  }
}

void Writer::raw(const void* p, std::size_t n) {
  os_.write(static_cast<const char*>(p), static_cast<std::streamsize>(n));
  sum_.update(p, n);
}

void Writer::header(const Shape& shape, const Counters& c) {
  raw(kMagic, sizeof kMagic);
  pod(kVersion);
  pod(kByteOrder);
  pod(shape.element_code);
  pod(shape.element_size);
  for (std::int64_t v :
       {shape.capacity, shape.frame_size, shape.stack, shape.action_dim, shape.episode_reserve})
    pod(v);
  for (std::int64_t v : {c.frames_written, c.added, c.oldest, c.episode_first}) pod(v);
  pod(c.phase);
}

void Writer::finish() {
  const std::uint64_t sum = sum_.value();  // not itself part of the sum
  os_.write(reinterpret_cast<const char*>(&sum), sizeof sum);
  if (!os_) throw Error("replay memory: writing the checkpoint failed");
}

void Reader::raw(void* p, std::size_t n) {
  is_.read(static_cast<char*>(p), static_cast<std::streamsize>(n));
  if (static_cast<std::size_t>(is_.gcount()) != n)
    throw Error("replay memory: checkpoint is truncated");
  sum_.update(p, n);
}

namespace {
void validate_counters(const Counters& c, std::int64_t capacity) {
  const bool ok = c.phase <= 2 && c.frames_written >= 0 && c.added >= 0 && c.oldest >= 0 &&
                  c.oldest <= c.added && c.added - c.oldest <= capacity &&
                  // Every frame is an episode's first frame or the s' of a transition.
                  (c.phase == 0 ? (c.frames_written == 0 && c.added == 0 && c.oldest == 0 &&
                                   c.episode_first == 0)
                                : (c.added < c.frames_written && c.episode_first >= 0 &&
                                   c.episode_first < c.frames_written));
  if (!ok) throw Error("replay memory: corrupt checkpoint (inconsistent counters)");
}
}  // namespace

Counters Reader::header(const Shape& expected) {
  char magic[sizeof kMagic];
  raw(magic, sizeof magic);
  if (std::memcmp(magic, kMagic, sizeof kMagic) != 0)
    throw Error("replay memory: not a replay memory checkpoint (bad magic)");
  const auto version = pod<std::uint32_t>();
  if (version != kVersion)
    throw Error("replay memory: checkpoint version " + std::to_string(version) +
                " is not supported (expected " + std::to_string(kVersion) + ")");
  if (pod<std::uint32_t>() != kByteOrder)
    throw Error("replay memory: checkpoint was written with another byte order");
  const auto code = pod<std::uint32_t>();
  const auto elem_size = pod<std::uint32_t>();
  if (code != expected.element_code || elem_size != expected.element_size)
    throw Error(std::string("replay memory: checkpoint holds ") + element_name(code) +
                " frames, this memory " + element_name(expected.element_code));
  // A checkpoint loaded into a differently configured run is a mistake worth an error,
  // capacity included (docs/replay.md, "Checkpoints").
  const char* names[] = {"capacity", "frame_size", "stack", "action_dim", "episode_reserve"};
  const std::int64_t mine[] = {expected.capacity, expected.frame_size, expected.stack,
                               expected.action_dim, expected.episode_reserve};
  for (int i = 0; i < 5; ++i) {
    const auto v = pod<std::int64_t>();
    if (v != mine[i])
      throw Error("replay memory: checkpoint has " + std::string(names[i]) + " " +
                  std::to_string(v) + ", this memory " + std::to_string(mine[i]));
  }
  Counters c;
  c.frames_written = pod<std::int64_t>();
  c.added = pod<std::int64_t>();
  c.oldest = pod<std::int64_t>();
  c.episode_first = pod<std::int64_t>();
  c.phase = pod<std::uint8_t>();
  validate_counters(c, expected.capacity);
  return c;
}

void Reader::finish() {
  const std::uint64_t expected = sum_.value();
  if (pod<std::uint64_t>() != expected)
    throw Error("replay memory: corrupt checkpoint (checksum mismatch)");
}

}  // namespace cdacn::agent::replay_file
