#pragma once
// Replay memory D (thesis section VII, Algorithm 2, steps 2-3): stores transitions
// (s, a, r, s', terminal) and samples minibatches uniformly with replacement.
//
// Observations are stacks of the last `stack` frames (env/frame_stack.hpp). Storing each stack
// per transition would keep every frame 2 * stack times; instead each frame is stored once in a
// ring and a stacked observation is rebuilt at sampling time from consecutive frames of one
// episode, with slots before the episode's first frame filled by the first frame (what
// FrameStack shows right after reset). 100k pixel transitions then take 743 MB (docs/replay.md).
//
// Plain C++ on purpose (no LibTorch): the learner wraps Batch's buffers with torch::from_blob.
// The member functions are in replay_memory.cpp, compiled for the two element types used;
// the checkpoint format is in replay_file.hpp.
//
// Indices used below:
//   frame serial g      - frames ever written, 0, 1, 2, ...; lives in ring slot g % frame_slots
//   transition serial t - transitions ever added; its metadata lives in slot t % capacity
// A transition t starts at frame start(t) (its s) and ends at start(t) + 1 (its s'); first(t)
// is the serial of its episode's first frame. Its stacks read frames
// max(start - stack + 1, first) .. start + 1, all from its own episode by construction.
// Frames are written in serial order, so the frames still held are exactly the newest
// frame_slots ones, and the sampleable transitions are a suffix [oldest(), added()) of the
// transition serials (the frames needed grow with t).
#include <cstdint>
#include <istream>
#include <memory>
#include <ostream>
#include <span>
#include <type_traits>
#include <vector>

#include "core/rng.hpp"

namespace cdacn::agent {

namespace replay_file {
struct Shape;
}

template <class T>
class ReplayMemory {
  static_assert(std::is_same_v<T, std::uint8_t> || std::is_same_v<T, float>,
                "ReplayMemory holds uint8 pixel frames or float state vectors");

 public:
  // A minibatch. The buffers are reused across sample() calls: after the first call at a
  // given batch size no further allocation happens.
  struct Batch {
    std::int64_t size = 0;            // samples in the batch
    std::vector<T> obs;               // size x stack x frame_size, oldest frame first
    std::vector<T> next_obs;          // same layout, the stack after the step
    std::vector<float> action;        // size x action_dim
    std::vector<float> reward;        // size
    std::vector<float> terminated;    // size: 1 = terminal, do not bootstrap; 0 otherwise
                                      // (a time-limit truncation is 0: bootstrap through it)
    std::vector<std::int64_t> index;  // transition serial of each sample (0 = first added)

    // Appends the samples of `other` (a batch of a memory with the same sizes): one minibatch
    // drawn from two memories, e.g. agent experience and demonstrations.
    void append(const Batch& other);
  };

  // Slack for episode-final frames (see frame_slots()). With this default, `capacity`
  // transitions are retained once full whenever episodes have >= 20 transitions.
  static std::int64_t default_episode_reserve(std::int64_t capacity);
  // Frame ring size: `capacity` transition start frames, stack - 1 history frames before
  // the oldest one, and one frame per episode in the window that starts no transition (its
  // final frame, or the latest frame of the episode in progress).
  static std::int64_t frame_slots_for(std::int64_t capacity, std::int64_t stack,
                                      std::int64_t episode_reserve);
  // Bytes held by a memory of these sizes (what bytes() returns), computed without
  // allocating it. Error for sizes the constructor would refuse.
  static std::int64_t bytes_for(std::int64_t capacity, std::int64_t frame_size, std::int64_t stack,
                                std::int64_t action_dim, std::int64_t episode_reserve);
  static std::int64_t bytes_for(std::int64_t capacity, std::int64_t frame_size, std::int64_t stack,
                                std::int64_t action_dim);

  // Error (one line, "replay memory: ...") for sizes out of range (docs/replay.md) or when
  // the buffers cannot be allocated.
  ReplayMemory(std::int64_t capacity, std::int64_t frame_size, std::int64_t stack,
               std::int64_t action_dim);
  ReplayMemory(std::int64_t capacity, std::int64_t frame_size, std::int64_t stack,
               std::int64_t action_dim, std::int64_t episode_reserve);

  // Movable (load() swaps a validated temporary in), not copyable: a copy of a full pixel
  // memory is most of a gigabyte and is never what the caller meant.
  ReplayMemory(ReplayMemory&&) noexcept;
  ReplayMemory& operator=(ReplayMemory&&) noexcept;
  ReplayMemory(const ReplayMemory&) = delete;
  ReplayMemory& operator=(const ReplayMemory&) = delete;
  ~ReplayMemory();

  // Starts an episode with its first frame (the observation after reset).
  void begin_episode(std::span<const T> first_frame);

  // Appends the transition from the latest frame to next_frame, taken with `action`.
  // Error before any begin_episode() or after the episode ended, for wrong sizes and for
  // non-finite values; a failed call changes nothing.
  void add(std::span<const float> action, float reward, bool terminated, bool truncated,
           std::span<const T> next_frame);

  // Number of sampleable transitions.
  std::int64_t size() const { return added_ - oldest_; }
  bool empty() const { return size() == 0; }
  // Sampleable transitions are the serials [oldest(), added()).
  std::int64_t oldest() const { return oldest_; }
  std::int64_t added() const { return added_; }

  std::int64_t capacity() const { return capacity_; }
  std::int64_t frame_size() const { return frame_size_; }
  std::int64_t stack() const { return stack_; }
  std::int64_t action_dim() const { return action_dim_; }
  std::int64_t episode_reserve() const { return reserve_; }
  std::int64_t frame_slots() const { return slots_; }
  // Elements in one stacked observation.
  std::int64_t observation_size() const { return stack_ * frame_size_; }
  // Bytes held by the frame ring and the transition metadata.
  std::int64_t bytes() const;

  // `batch` transitions drawn uniformly with replacement from the sampleable ones
  // (one rng.below(size()) per sample).
  void sample(Rng& rng, std::int64_t batch, Batch& out) const;

  // Checkpoint of the whole memory (format in docs/replay.md and replay_file.hpp). Native
  // byte order. Error if the stream fails.
  void save(std::ostream& os) const;

  // Replaces the contents with a checkpoint written by save() of a memory with the same
  // element type and sizes. Throws Error on truncated, corrupt or mismatched input and then
  // leaves this memory unchanged (the checkpoint is read into a temporary, then swapped in).
  void load(std::istream& is);

 private:
  enum class Phase : std::uint8_t { idle = 0, open = 1, ended = 2 };

  replay_file::Shape shape() const;
  void allocate();
  void check_frame(std::span<const T> f, const char* what) const;
  T* frame(std::int64_t g);
  const T* frame(std::int64_t g) const;
  // Serial of the oldest frame still in the ring.
  std::int64_t first_held() const;
  void write_frame(std::span<const T> f);
  // Oldest frame serial the stacks of transition t read.
  std::int64_t needed_from(std::int64_t t) const;
  // Called after every frame write: forget transitions whose metadata slot was reused or
  // one of whose frames was overwritten. Amortised O(1): oldest_ only moves forward.
  void drop_unsampleable();
  // The stacked observation ending at frame g of the episode starting at frame `first`.
  void copy_stack(std::int64_t g, std::int64_t first, T* dst) const;
  void resize(Batch& out, std::int64_t batch) const;
  void validate_transition(std::int64_t t, std::int64_t previous_start) const;

  std::int64_t capacity_, frame_size_, stack_, action_dim_, reserve_, slots_;
  std::unique_ptr<T[]> frames_;            // slots_ x frame_size_
  std::unique_ptr<std::int64_t[]> start_;  // per transition slot
  std::unique_ptr<std::int64_t[]> first_;
  std::unique_ptr<float[]> action_;  // capacity_ x action_dim_
  std::unique_ptr<float[]> reward_;
  std::unique_ptr<std::uint8_t[]> terminated_;  // 0 or 1

  std::int64_t frames_written_ = 0;  // frame serials issued
  std::int64_t added_ = 0;           // transition serials issued
  std::int64_t oldest_ = 0;          // oldest sampleable transition serial
  std::int64_t episode_first_ = 0;   // first frame serial of the current episode
  Phase phase_ = Phase::idle;
};

using PixelReplay = ReplayMemory<std::uint8_t>;
using StateReplay = ReplayMemory<float>;

// Compiled once in replay_memory.cpp.
extern template class ReplayMemory<std::uint8_t>;
extern template class ReplayMemory<float>;

}  // namespace cdacn::agent
