#pragma once
// The on-disk format of a replay memory checkpoint, replay.bin (field table in docs/replay.md,
// "Checkpoints"). ReplayMemory<T>::save()/load() stream their frames and transitions through
// Writer and Reader; this unit owns the header (magic, version, byte-order mark, element type,
// sizes, counters), its checks and the checksum, so the format has one home. Checkpoints of
// earlier runs must keep loading: any change to what is written here needs a new version.
#include <cstddef>
#include <cstdint>
#include <istream>
#include <ostream>

#include "core/hash.hpp"

namespace cdacn::agent::replay_file {

// Element type codes stored in the header.
template <class T>
struct ElementCode;
template <>
struct ElementCode<std::uint8_t> {
  static constexpr std::uint32_t value = 1;
};
template <>
struct ElementCode<float> {
  static constexpr std::uint32_t value = 2;
};
// "uint8", "float32" or "unknown", for error messages.
const char* element_name(std::uint32_t code);

// What a memory is: a checkpoint loads only into a memory of the same shape.
struct Shape {
  std::uint32_t element_code = 0, element_size = 0;
  std::int64_t capacity = 0, frame_size = 0, stack = 0, action_dim = 0, episode_reserve = 0;
};

// Where a memory stands. phase: 0 no episode yet, 1 episode open, 2 episode ended.
struct Counters {
  std::int64_t frames_written = 0, added = 0, oldest = 0, episode_first = 0;
  std::uint8_t phase = 0;
};

// Checksum of everything before it: 64-bit multiply-xor over 8-byte words (FNV-1a 64's
// offset basis and prime, then a xorshift). Not FNV-1a: it is what version 1 files store.
// Each step is a bijection of the state for a fixed word and differs for different words, so
// any change confined to one word is always detected; how bytes are grouped into update()
// calls is part of the format (each field, each frame, each action is one call).
class Checksum {
 public:
  void update(const void* data, std::size_t n);
  std::uint64_t value() const { return h_; }

 private:
  std::uint64_t h_ = Fnv1a::kOffsetBasis;
};

class Writer {
 public:
  explicit Writer(std::ostream& os) : os_(os) {}
  // Magic, version, byte-order mark, shape and counters.
  void header(const Shape& shape, const Counters& counters);
  void raw(const void* p, std::size_t n);
  template <class V>
  void pod(const V& v) {
    raw(&v, sizeof v);
  }
  // Appends the checksum; Error "replay memory: writing the checkpoint failed" if the stream
  // failed anywhere.
  void finish();

 private:
  std::ostream& os_;
  Checksum sum_;
};

class Reader {
 public:
  explicit Reader(std::istream& is) : is_(is) {}
  // Reads and checks the header against the memory it is loaded into: Error (prefixed
  // "replay memory:") on bad magic, another version or byte order, another element type or
  // size, or inconsistent counters. Checked field by field in file order, so a truncated file
  // reports the first field it lacks.
  Counters header(const Shape& expected);
  // Error "replay memory: checkpoint is truncated" on a short read.
  void raw(void* p, std::size_t n);
  template <class V>
  V pod() {
    V v;
    raw(&v, sizeof v);
    return v;
  }
  // Reads the stored checksum; Error if it differs from the bytes read.
  void finish();

 private:
  std::istream& is_;
  Checksum sum_;
};

}  // namespace cdacn::agent::replay_file
