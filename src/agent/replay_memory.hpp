#pragma once
// Replay memory D (SPEC section 1, steps 2-3): stores transitions (s, a, r, s', terminal) and
// samples minibatches uniformly with replacement.
//
// Observations are stacks of the last `stack` frames (env/frame_stack.hpp). Storing each stack
// per transition would keep every frame 2 * stack times; instead each frame is stored once in a
// ring and a stacked observation is rebuilt at sampling time from consecutive frames of one
// episode, with slots before the episode's first frame filled by the first frame (what
// FrameStack shows right after reset). 100k pixel transitions then take 743 MB (docs/replay.md).
//
// Plain C++ on purpose (no LibTorch): the learner wraps Batch's buffers with torch::from_blob.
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
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <istream>
#include <memory>
#include <new>
#include <ostream>
#include <span>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "core/error.hpp"
#include "core/rng.hpp"

namespace cdacn::agent {

namespace replay_detail {

// Checksum of a checkpoint: 64-bit multiply-xor over 8-byte words. Each step is a bijection
// of the state for a fixed word and differs for different words, so any change confined to
// one word is always detected; the checkpoint format fixes how bytes are grouped into calls.
class Checksum {
 public:
  void update(const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (; n >= 8; n -= 8, p += 8) {
      std::uint64_t w;
      std::memcpy(&w, p, 8);
      mix(w);
    }
    if (n > 0) {
      std::uint64_t w = 0;
      std::memcpy(&w, p, n);
      mix(w ^ (static_cast<std::uint64_t>(n) << 56));
    }
  }
  std::uint64_t value() const { return h_; }

 private:
  void mix(std::uint64_t w) {
    h_ = (h_ ^ w) * 0x100000001b3ULL;
    h_ ^= h_ >> 29;
  }
  std::uint64_t h_ = 0xcbf29ce484222325ULL;
};

template <class T>
struct ElementCode;
template <>
struct ElementCode<std::uint8_t> {
  static constexpr std::uint32_t value = 1;
  static constexpr const char* name = "uint8";
};
template <>
struct ElementCode<float> {
  static constexpr std::uint32_t value = 2;
  static constexpr const char* name = "float32";
};

inline const char* element_name(std::uint32_t code) {
  return code == 1 ? "uint8" : code == 2 ? "float32" : "unknown";
}

}  // namespace replay_detail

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
    void append(const Batch& other) {
      size += other.size;
      obs.insert(obs.end(), other.obs.begin(), other.obs.end());
      next_obs.insert(next_obs.end(), other.next_obs.begin(), other.next_obs.end());
      action.insert(action.end(), other.action.begin(), other.action.end());
      reward.insert(reward.end(), other.reward.begin(), other.reward.end());
      terminated.insert(terminated.end(), other.terminated.begin(), other.terminated.end());
      index.insert(index.end(), other.index.begin(), other.index.end());
    }
  };

  // Slack for episode-final frames (see frame_slots()). With this default, `capacity`
  // transitions are retained once full whenever episodes have >= 20 transitions.
  static std::int64_t default_episode_reserve(std::int64_t capacity) {
    return capacity < 1 ? 1 : capacity / 20 + (capacity % 20 != 0) + 1;  // ceil(C/20) + 1
  }
  // Frame ring size: `capacity` transition start frames, stack - 1 history frames before
  // the oldest one, and one frame per episode in the window that starts no transition (its
  // final frame, or the latest frame of the episode in progress).
  static std::int64_t frame_slots_for(std::int64_t capacity, std::int64_t stack,
                                      std::int64_t episode_reserve) {
    return capacity + (stack - 1) + episode_reserve;
  }
  // Bytes held by a memory of these sizes (what bytes() returns), computed without
  // allocating it.
  static std::int64_t bytes_for(std::int64_t capacity, std::int64_t frame_size,
                                std::int64_t stack, std::int64_t action_dim,
                                std::int64_t episode_reserve) {
    validate_sizes(capacity, frame_size, stack, action_dim, episode_reserve);
    return frame_slots_for(capacity, stack, episode_reserve) * frame_size *
               static_cast<std::int64_t>(sizeof(T)) +
           capacity * transition_bytes(action_dim);
  }
  static std::int64_t bytes_for(std::int64_t capacity, std::int64_t frame_size,
                                std::int64_t stack, std::int64_t action_dim) {
    return bytes_for(capacity, frame_size, stack, action_dim,
                     default_episode_reserve(capacity));
  }

  ReplayMemory(std::int64_t capacity, std::int64_t frame_size, std::int64_t stack,
               std::int64_t action_dim)
      : ReplayMemory(capacity, frame_size, stack, action_dim,
                     default_episode_reserve(capacity)) {}

  ReplayMemory(std::int64_t capacity, std::int64_t frame_size, std::int64_t stack,
               std::int64_t action_dim, std::int64_t episode_reserve)
      : capacity_((validate_sizes(capacity, frame_size, stack, action_dim, episode_reserve),
                   capacity)),
        frame_size_(frame_size),
        stack_(stack),
        action_dim_(action_dim),
        reserve_(episode_reserve),
        slots_(frame_slots_for(capacity, stack, episode_reserve)) {
    allocate();
  }

  // Movable (load() swaps a validated temporary in), not copyable: a copy of a full pixel
  // memory is most of a gigabyte and is never what the caller meant.
  ReplayMemory(ReplayMemory&&) noexcept = default;
  ReplayMemory& operator=(ReplayMemory&&) noexcept = default;
  ReplayMemory(const ReplayMemory&) = delete;
  ReplayMemory& operator=(const ReplayMemory&) = delete;

  // Starts an episode with its first frame (the observation after reset).
  void begin_episode(std::span<const T> first_frame) {
    check_frame(first_frame, "begin_episode(): first frame");
    write_frame(first_frame);
    episode_first_ = frames_written_ - 1;
    phase_ = Phase::open;
    drop_unsampleable();
  }

  // Appends the transition from the latest frame to next_frame, taken with `action`.
  void add(std::span<const float> action, float reward, bool terminated, bool truncated,
           std::span<const T> next_frame) {
    if (phase_ == Phase::idle)
      throw Error("replay memory: add() before begin_episode()");
    if (phase_ == Phase::ended)
      throw Error(
          "replay memory: add() after the episode ended (terminated or truncated); "
          "call begin_episode() first");
    if (static_cast<std::int64_t>(action.size()) != action_dim_)
      throw Error("replay memory: add(): action has " + std::to_string(action.size()) +
                  " elements, expected " + std::to_string(action_dim_));
    for (std::size_t i = 0; i < action.size(); ++i)
      if (!std::isfinite(action[i]))
        throw Error("replay memory: add(): action[" + std::to_string(i) + "] is not finite");
    if (!std::isfinite(reward)) throw Error("replay memory: add(): reward is not finite");
    check_frame(next_frame, "add(): next frame");

    const std::int64_t start = frames_written_ - 1;  // the latest frame: this step's s
    write_frame(next_frame);
    const std::int64_t s = added_ % capacity_;
    start_[s] = start;
    first_[s] = episode_first_;
    std::copy(action.begin(), action.end(), action_.get() + s * action_dim_);
    reward_[s] = reward;
    terminated_[s] = terminated ? 1 : 0;  // terminated wins if both are set: no bootstrap
    ++added_;
    if (terminated || truncated) phase_ = Phase::ended;
    drop_unsampleable();
  }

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
  std::int64_t bytes() const { return bytes_for(capacity_, frame_size_, stack_, action_dim_, reserve_); }

  // `batch` transitions drawn uniformly with replacement from the sampleable ones
  // (one rng.below(size()) per sample).
  void sample(Rng& rng, std::int64_t batch, Batch& out) const {
    if (batch < 1)
      throw Error("replay memory: sample(): batch must be >= 1, got " + std::to_string(batch));
    if (empty()) throw Error("replay memory: sample() from an empty memory");
    resize(out, batch);
    const auto n = static_cast<std::uint64_t>(size());
    const std::int64_t obs_size = observation_size();
    for (std::int64_t b = 0; b < batch; ++b) {
      const std::int64_t t = oldest_ + static_cast<std::int64_t>(rng.below(n));
      const std::int64_t s = t % capacity_;
      copy_stack(start_[s], first_[s], out.obs.data() + b * obs_size);
      copy_stack(start_[s] + 1, first_[s], out.next_obs.data() + b * obs_size);
      std::memcpy(out.action.data() + b * action_dim_, action_.get() + s * action_dim_,
                  static_cast<std::size_t>(action_dim_) * sizeof(float));
      out.reward[b] = reward_[s];
      out.terminated[b] = terminated_[s] ? 1.0f : 0.0f;
      out.index[b] = t;
    }
  }

  // Checkpoint of the whole memory (format in docs/replay.md). Native byte order.
  void save(std::ostream& os) const {
    Writer w{os, {}};
    w.raw(kMagic, sizeof kMagic);
    w.pod(kVersion);
    w.pod(kByteOrder);
    w.pod(replay_detail::ElementCode<T>::value);
    w.pod(static_cast<std::uint32_t>(sizeof(T)));
    for (std::int64_t v : {capacity_, frame_size_, stack_, action_dim_, reserve_}) w.pod(v);
    for (std::int64_t v : {frames_written_, added_, oldest_, episode_first_}) w.pod(v);
    w.pod(static_cast<std::uint8_t>(phase_));
    const std::size_t frame_bytes = static_cast<std::size_t>(frame_size_) * sizeof(T);
    for (std::int64_t g = first_held(); g < frames_written_; ++g) w.raw(frame(g), frame_bytes);
    for (std::int64_t t = oldest_; t < added_; ++t) {
      const std::int64_t s = t % capacity_;
      w.pod(start_[s]);
      w.pod(first_[s]);
      w.raw(action_.get() + s * action_dim_, static_cast<std::size_t>(action_dim_) * sizeof(float));
      w.pod(reward_[s]);
      w.pod(terminated_[s]);
    }
    const std::uint64_t sum = w.sum.value();
    os.write(reinterpret_cast<const char*>(&sum), sizeof sum);
    if (!os) throw Error("replay memory: writing the checkpoint failed");
  }

  // Replaces the contents with a checkpoint written by save() of a memory with the same
  // element type and sizes. Throws Error on truncated, corrupt or mismatched input and then
  // leaves this memory unchanged (the checkpoint is read into a temporary, then swapped in).
  void load(std::istream& is) {
    Reader r{is, {}};
    char magic[sizeof kMagic];
    r.raw(magic, sizeof magic);
    if (std::memcmp(magic, kMagic, sizeof kMagic) != 0)
      throw Error("replay memory: not a replay memory checkpoint (bad magic)");
    const auto version = r.pod<std::uint32_t>();
    if (version != kVersion)
      throw Error("replay memory: checkpoint version " + std::to_string(version) +
                  " is not supported (expected " + std::to_string(kVersion) + ")");
    if (r.pod<std::uint32_t>() != kByteOrder)
      throw Error("replay memory: checkpoint was written with another byte order");
    const auto code = r.pod<std::uint32_t>();
    const auto elem_size = r.pod<std::uint32_t>();
    if (code != replay_detail::ElementCode<T>::value || elem_size != sizeof(T))
      throw Error(std::string("replay memory: checkpoint holds ") +
                  replay_detail::element_name(code) + " frames, this memory " +
                  replay_detail::ElementCode<T>::name);
    const char* names[] = {"capacity", "frame_size", "stack", "action_dim", "episode_reserve"};
    const std::int64_t mine[] = {capacity_, frame_size_, stack_, action_dim_, reserve_};
    for (int i = 0; i < 5; ++i) {
      const auto v = r.pod<std::int64_t>();
      if (v != mine[i])
        throw Error("replay memory: checkpoint has " + std::string(names[i]) + " " +
                    std::to_string(v) + ", this memory " + std::to_string(mine[i]));
    }
    const auto written = r.pod<std::int64_t>();
    const auto added = r.pod<std::int64_t>();
    const auto oldest = r.pod<std::int64_t>();
    const auto episode_first = r.pod<std::int64_t>();
    const auto phase = r.pod<std::uint8_t>();
    validate_counters(written, added, oldest, episode_first, phase);

    ReplayMemory tmp(capacity_, frame_size_, stack_, action_dim_, reserve_);
    tmp.frames_written_ = written;
    tmp.added_ = added;
    tmp.oldest_ = oldest;
    tmp.episode_first_ = episode_first;
    tmp.phase_ = static_cast<Phase>(phase);
    const std::size_t frame_bytes = static_cast<std::size_t>(frame_size_) * sizeof(T);
    for (std::int64_t g = tmp.first_held(); g < written; ++g) {
      r.raw(tmp.frame(g), frame_bytes);
      if constexpr (std::is_floating_point_v<T>)
        for (std::int64_t i = 0; i < frame_size_; ++i)
          if (!std::isfinite(tmp.frame(g)[i]))
            throw Error("replay memory: corrupt checkpoint (non-finite frame value)");
    }
    std::int64_t previous_start = -1;
    for (std::int64_t t = oldest; t < added; ++t) {
      const std::int64_t s = t % capacity_;
      tmp.start_[s] = r.pod<std::int64_t>();
      tmp.first_[s] = r.pod<std::int64_t>();
      r.raw(tmp.action_.get() + s * action_dim_, static_cast<std::size_t>(action_dim_) * sizeof(float));
      tmp.reward_[s] = r.pod<float>();
      tmp.terminated_[s] = r.pod<std::uint8_t>();
      tmp.validate_transition(t, previous_start);
      previous_start = tmp.start_[s];
    }
    const std::uint64_t expected = r.sum.value();
    if (r.pod<std::uint64_t>() != expected)
      throw Error("replay memory: corrupt checkpoint (checksum mismatch)");
    *this = std::move(tmp);
  }

 private:
  enum class Phase : std::uint8_t { idle = 0, open = 1, ended = 2 };

  static constexpr char kMagic[8] = {'C', 'D', 'A', 'C', 'N', 'R', 'P', 'M'};
  static constexpr std::uint32_t kVersion = 1;
  static constexpr std::uint32_t kByteOrder = 0x01020304;

  // Per transition: start and first serials, the action, the reward, the terminal flag.
  static std::int64_t transition_bytes(std::int64_t action_dim) {
    return 2 * static_cast<std::int64_t>(sizeof(std::int64_t)) +
           action_dim * static_cast<std::int64_t>(sizeof(float)) +
           static_cast<std::int64_t>(sizeof(float)) + 1;
  }

  // The bounds keep every size product far inside int64 (< 2^57 bytes).
  static void validate_sizes(std::int64_t capacity, std::int64_t frame_size, std::int64_t stack,
                             std::int64_t action_dim, std::int64_t episode_reserve) {
    auto check = [](const char* what, std::int64_t v, std::int64_t lo, std::int64_t hi) {
      if (v < lo || v > hi)
        throw Error("replay memory: " + std::string(what) + " must be in [" +
                    std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                    std::to_string(v));
    };
    check("capacity", capacity, 1, std::int64_t{1} << 32);
    check("frame_size", frame_size, 1, std::int64_t{1} << 22);
    check("stack", stack, 1, 64);
    check("action_dim", action_dim, 1, 4096);
    // More than capacity + 1 episodes can never touch the window of retained transitions.
    check("episode_reserve", episode_reserve, 1, capacity + 1);
  }

  template <class U>
  static std::unique_ptr<U[]> buffer(std::int64_t n) {
    try {
      return std::make_unique_for_overwrite<U[]>(static_cast<std::size_t>(n));
    } catch (const std::bad_alloc&) {
      throw Error("replay memory: cannot allocate " + std::to_string(n * sizeof(U)) + " bytes");
    }
  }

  // Uninitialised on purpose: a full-size pixel ring is hundreds of MB, and no slot is read
  // before it is written (pages are committed as the ring fills).
  void allocate() {
    frames_ = buffer<T>(slots_ * frame_size_);
    start_ = buffer<std::int64_t>(capacity_);
    first_ = buffer<std::int64_t>(capacity_);
    action_ = buffer<float>(capacity_ * action_dim_);
    reward_ = buffer<float>(capacity_);
    terminated_ = buffer<std::uint8_t>(capacity_);
  }

  void check_frame(std::span<const T> f, const char* what) const {
    if (static_cast<std::int64_t>(f.size()) != frame_size_)
      throw Error("replay memory: " + std::string(what) + " has " + std::to_string(f.size()) +
                  " elements, expected " + std::to_string(frame_size_));
    if constexpr (std::is_floating_point_v<T>)
      for (std::size_t i = 0; i < f.size(); ++i)
        if (!std::isfinite(f[i]))
          throw Error("replay memory: " + std::string(what) + " element " + std::to_string(i) +
                      " is not finite");
  }

  T* frame(std::int64_t g) { return frames_.get() + (g % slots_) * frame_size_; }
  const T* frame(std::int64_t g) const { return frames_.get() + (g % slots_) * frame_size_; }
  // Serial of the oldest frame still in the ring.
  std::int64_t first_held() const { return std::max<std::int64_t>(0, frames_written_ - slots_); }

  void write_frame(std::span<const T> f) {
    std::memcpy(frame(frames_written_), f.data(), f.size() * sizeof(T));
    ++frames_written_;
  }

  // Oldest frame serial the stacks of transition t read.
  std::int64_t needed_from(std::int64_t t) const {
    const std::int64_t s = t % capacity_;
    return std::max(start_[s] - (stack_ - 1), first_[s]);
  }

  // Called after every frame write: forget transitions whose metadata slot was reused or
  // one of whose frames was overwritten. Amortised O(1): oldest_ only moves forward.
  void drop_unsampleable() {
    oldest_ = std::max(oldest_, added_ - capacity_);
    const std::int64_t held = first_held();
    while (oldest_ < added_ && needed_from(oldest_) < held) ++oldest_;
  }

  // The stacked observation ending at frame g of the episode starting at frame `first`.
  void copy_stack(std::int64_t g, std::int64_t first, T* dst) const {
    const std::size_t frame_bytes = static_cast<std::size_t>(frame_size_) * sizeof(T);
    for (std::int64_t j = 0; j < stack_; ++j)
      std::memcpy(dst + j * frame_size_, frame(std::max(g - (stack_ - 1) + j, first)),
                  frame_bytes);
  }

  void resize(Batch& out, std::int64_t batch) const {
    const auto n = static_cast<std::size_t>(batch);
    out.size = batch;
    out.obs.resize(n * static_cast<std::size_t>(observation_size()));
    out.next_obs.resize(n * static_cast<std::size_t>(observation_size()));
    out.action.resize(n * static_cast<std::size_t>(action_dim_));
    out.reward.resize(n);
    out.terminated.resize(n);
    out.index.resize(n);
  }

  void validate_counters(std::int64_t written, std::int64_t added, std::int64_t oldest,
                         std::int64_t episode_first, std::uint8_t phase) const {
    const bool ok =
        phase <= 2 && written >= 0 && added >= 0 && oldest >= 0 && oldest <= added &&
        added - oldest <= capacity_ &&
        // Every frame is an episode's first frame or the s' of a transition.
        (phase == 0 ? (written == 0 && added == 0 && oldest == 0 && episode_first == 0)
                    : (added < written && episode_first >= 0 && episode_first < written));
    if (!ok) throw Error("replay memory: corrupt checkpoint (inconsistent counters)");
  }

  void validate_transition(std::int64_t t, std::int64_t previous_start) const {
    const std::int64_t s = t % capacity_;
    bool ok = first_[s] >= 0 && first_[s] <= start_[s] && start_[s] > previous_start &&
              start_[s] + 1 < frames_written_ && needed_from(t) >= first_held() &&
              std::isfinite(reward_[s]) && terminated_[s] <= 1;
    for (std::int64_t i = 0; i < action_dim_; ++i)
      ok = ok && std::isfinite(action_[s * action_dim_ + i]);
    if (!ok)
      throw Error("replay memory: corrupt checkpoint (transition " + std::to_string(t) + ")");
  }

  struct Writer {
    std::ostream& os;
    replay_detail::Checksum sum;
    void raw(const void* p, std::size_t n) {
      os.write(static_cast<const char*>(p), static_cast<std::streamsize>(n));
      sum.update(p, n);
    }
    template <class V>
    void pod(const V& v) {
      raw(&v, sizeof v);
    }
  };

  struct Reader {
    std::istream& is;
    replay_detail::Checksum sum;
    void raw(void* p, std::size_t n) {
      is.read(static_cast<char*>(p), static_cast<std::streamsize>(n));
      if (static_cast<std::size_t>(is.gcount()) != n)
        throw Error("replay memory: checkpoint is truncated");
      sum.update(p, n);
    }
    template <class V>
    V pod() {
      V v;
      raw(&v, sizeof v);
      return v;
    }
  };

  std::int64_t capacity_, frame_size_, stack_, action_dim_, reserve_, slots_;
  std::unique_ptr<T[]> frames_;                 // slots_ x frame_size_
  std::unique_ptr<std::int64_t[]> start_;       // per transition slot
  std::unique_ptr<std::int64_t[]> first_;
  std::unique_ptr<float[]> action_;             // capacity_ x action_dim_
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

// Instantiated once in replay_memory.cpp.
extern template class ReplayMemory<std::uint8_t>;
extern template class ReplayMemory<float>;

}  // namespace cdacn::agent
