// The member functions of ReplayMemory<T> (interface and index conventions in the header,
// layout in docs/replay.md), compiled for the two memories the agent uses: uint8 84x84 pixel
// frames and float low-dimensional states. The checkpoint format is in replay_file.cpp.
#include "agent/replay_memory.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <new>
#include <string>
#include <utility>

#include "agent/replay_file.hpp"
#include "core/error.hpp"

namespace cdacn::agent {

namespace {

// Per transition: start and first serials, the action, the reward, the terminal flag.
std::int64_t transition_bytes(std::int64_t action_dim) {
  return 2 * static_cast<std::int64_t>(sizeof(std::int64_t)) +
         action_dim * static_cast<std::int64_t>(sizeof(float)) +
         static_cast<std::int64_t>(sizeof(float)) + 1;
}

// The bounds keep every size product far inside int64 (< 2^57 bytes).
void validate_sizes(std::int64_t capacity, std::int64_t frame_size, std::int64_t stack,
                    std::int64_t action_dim, std::int64_t episode_reserve) {
  auto check = [](const char* what, std::int64_t v, std::int64_t lo, std::int64_t hi) {
    if (v < lo || v > hi)
      throw Error("replay memory: " + std::string(what) + " must be in [" + std::to_string(lo) +
                  ", " + std::to_string(hi) + "], got " + std::to_string(v));
  };
  check("capacity", capacity, 1, std::int64_t{1} << 32);
  check("frame_size", frame_size, 1, std::int64_t{1} << 22);
  check("stack", stack, 1, 64);
  check("action_dim", action_dim, 1, 4096);
  // More than capacity + 1 episodes can never touch the window of retained transitions.
  check("episode_reserve", episode_reserve, 1, capacity + 1);
}

template <class U>
std::unique_ptr<U[]> buffer(std::int64_t n) {
  try {
    return std::make_unique_for_overwrite<U[]>(static_cast<std::size_t>(n));
  } catch (const std::bad_alloc&) {
    throw Error("replay memory: cannot allocate " + std::to_string(n * sizeof(U)) + " bytes");
  }
}

}  // namespace

template <class T>
void ReplayMemory<T>::Batch::append(const Batch& other) {
  size += other.size;
  obs.insert(obs.end(), other.obs.begin(), other.obs.end());
  next_obs.insert(next_obs.end(), other.next_obs.begin(), other.next_obs.end());
  action.insert(action.end(), other.action.begin(), other.action.end());
  reward.insert(reward.end(), other.reward.begin(), other.reward.end());
  terminated.insert(terminated.end(), other.terminated.begin(), other.terminated.end());
  index.insert(index.end(), other.index.begin(), other.index.end());
}

template <class T>
std::int64_t ReplayMemory<T>::default_episode_reserve(std::int64_t capacity) {
  return capacity < 1 ? 1 : capacity / 20 + (capacity % 20 != 0) + 1;  // ceil(C/20) + 1
}

template <class T>
std::int64_t ReplayMemory<T>::frame_slots_for(std::int64_t capacity, std::int64_t stack,
                                              std::int64_t episode_reserve) {
  return capacity + (stack - 1) + episode_reserve;
}

template <class T>
std::int64_t ReplayMemory<T>::bytes_for(std::int64_t capacity, std::int64_t frame_size,
                                        std::int64_t stack, std::int64_t action_dim,
                                        std::int64_t episode_reserve) {
  validate_sizes(capacity, frame_size, stack, action_dim, episode_reserve);
  return frame_slots_for(capacity, stack, episode_reserve) * frame_size *
             static_cast<std::int64_t>(sizeof(T)) +
         capacity * transition_bytes(action_dim);
}

template <class T>
std::int64_t ReplayMemory<T>::bytes_for(std::int64_t capacity, std::int64_t frame_size,
                                        std::int64_t stack, std::int64_t action_dim) {
  return bytes_for(capacity, frame_size, stack, action_dim, default_episode_reserve(capacity));
}

template <class T>
ReplayMemory<T>::ReplayMemory(std::int64_t capacity, std::int64_t frame_size, std::int64_t stack,
                              std::int64_t action_dim)
    : ReplayMemory(capacity, frame_size, stack, action_dim, default_episode_reserve(capacity)) {}

template <class T>
ReplayMemory<T>::ReplayMemory(std::int64_t capacity, std::int64_t frame_size, std::int64_t stack,
                              std::int64_t action_dim, std::int64_t episode_reserve)
    : capacity_(
          (validate_sizes(capacity, frame_size, stack, action_dim, episode_reserve), capacity)),
      frame_size_(frame_size),
      stack_(stack),
      action_dim_(action_dim),
      reserve_(episode_reserve),
      slots_(frame_slots_for(capacity, stack, episode_reserve)) {
  allocate();
}

template <class T>
ReplayMemory<T>::ReplayMemory(ReplayMemory&&) noexcept = default;
template <class T>
ReplayMemory<T>& ReplayMemory<T>::operator=(ReplayMemory&&) noexcept = default;
template <class T>
ReplayMemory<T>::~ReplayMemory() = default;

template <class T>
void ReplayMemory<T>::begin_episode(std::span<const T> first_frame) {
  check_frame(first_frame, "begin_episode(): first frame");
  write_frame(first_frame);
  episode_first_ = frames_written_ - 1;
  phase_ = Phase::open;
  drop_unsampleable();
}

template <class T>
void ReplayMemory<T>::add(std::span<const float> action, float reward, bool terminated,
                          bool truncated, std::span<const T> next_frame) {
  if (phase_ == Phase::idle) throw Error("replay memory: add() before begin_episode()");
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

template <class T>
std::int64_t ReplayMemory<T>::bytes() const {
  return bytes_for(capacity_, frame_size_, stack_, action_dim_, reserve_);
}

template <class T>
void ReplayMemory<T>::sample(Rng& rng, std::int64_t batch, Batch& out) const {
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

template <class T>
replay_file::Shape ReplayMemory<T>::shape() const {
  return {replay_file::ElementCode<T>::value,
          static_cast<std::uint32_t>(sizeof(T)),
          capacity_,
          frame_size_,
          stack_,
          action_dim_,
          reserve_};
}

template <class T>
void ReplayMemory<T>::save(std::ostream& os) const {
  replay_file::Writer w(os);
  w.header(shape(),
           {frames_written_, added_, oldest_, episode_first_, static_cast<std::uint8_t>(phase_)});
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
  w.finish();
}

template <class T>
void ReplayMemory<T>::load(std::istream& is) {
  replay_file::Reader r(is);
  const replay_file::Counters c = r.header(shape());

  ReplayMemory tmp(capacity_, frame_size_, stack_, action_dim_, reserve_);
  tmp.frames_written_ = c.frames_written;
  tmp.added_ = c.added;
  tmp.oldest_ = c.oldest;
  tmp.episode_first_ = c.episode_first;
  tmp.phase_ = static_cast<Phase>(c.phase);
  const std::size_t frame_bytes = static_cast<std::size_t>(frame_size_) * sizeof(T);
  for (std::int64_t g = tmp.first_held(); g < c.frames_written; ++g) {
    r.raw(tmp.frame(g), frame_bytes);
    if constexpr (std::is_floating_point_v<T>)
      for (std::int64_t i = 0; i < frame_size_; ++i)
        if (!std::isfinite(tmp.frame(g)[i]))
          throw Error("replay memory: corrupt checkpoint (non-finite frame value)");
  }
  std::int64_t previous_start = -1;
  for (std::int64_t t = c.oldest; t < c.added; ++t) {
    const std::int64_t s = t % capacity_;
    tmp.start_[s] = r.pod<std::int64_t>();
    tmp.first_[s] = r.pod<std::int64_t>();
    r.raw(tmp.action_.get() + s * action_dim_,
          static_cast<std::size_t>(action_dim_) * sizeof(float));
    tmp.reward_[s] = r.pod<float>();
    tmp.terminated_[s] = r.pod<std::uint8_t>();
    tmp.validate_transition(t, previous_start);
    previous_start = tmp.start_[s];
  }
  r.finish();
  *this = std::move(tmp);
}

// Uninitialised on purpose: a full-size pixel ring is hundreds of MB, and no slot is read
// before it is written (pages are committed as the ring fills).
template <class T>
void ReplayMemory<T>::allocate() {
  frames_ = buffer<T>(slots_ * frame_size_);
  start_ = buffer<std::int64_t>(capacity_);
  first_ = buffer<std::int64_t>(capacity_);
  action_ = buffer<float>(capacity_ * action_dim_);
  reward_ = buffer<float>(capacity_);
  terminated_ = buffer<std::uint8_t>(capacity_);
}

template <class T>
void ReplayMemory<T>::check_frame(std::span<const T> f, const char* what) const {
  if (static_cast<std::int64_t>(f.size()) != frame_size_)
    throw Error("replay memory: " + std::string(what) + " has " + std::to_string(f.size()) +
                " elements, expected " + std::to_string(frame_size_));
  if constexpr (std::is_floating_point_v<T>)
    for (std::size_t i = 0; i < f.size(); ++i)
      if (!std::isfinite(f[i]))
        throw Error("replay memory: " + std::string(what) + " element " + std::to_string(i) +
                    " is not finite");
}

template <class T>
T* ReplayMemory<T>::frame(std::int64_t g) {
  return frames_.get() + (g % slots_) * frame_size_;
}

template <class T>
const T* ReplayMemory<T>::frame(std::int64_t g) const {
  return frames_.get() + (g % slots_) * frame_size_;
}

template <class T>
std::int64_t ReplayMemory<T>::first_held() const {
  return std::max<std::int64_t>(0, frames_written_ - slots_);
}

template <class T>
void ReplayMemory<T>::write_frame(std::span<const T> f) {
  std::memcpy(frame(frames_written_), f.data(), f.size() * sizeof(T));
  ++frames_written_;
}

template <class T>
std::int64_t ReplayMemory<T>::needed_from(std::int64_t t) const {
  const std::int64_t s = t % capacity_;
  return std::max(start_[s] - (stack_ - 1), first_[s]);
}

template <class T>
void ReplayMemory<T>::drop_unsampleable() {
  oldest_ = std::max(oldest_, added_ - capacity_);
  const std::int64_t held = first_held();
  while (oldest_ < added_ && needed_from(oldest_) < held) ++oldest_;
}

template <class T>
void ReplayMemory<T>::copy_stack(std::int64_t g, std::int64_t first, T* dst) const {
  const std::size_t frame_bytes = static_cast<std::size_t>(frame_size_) * sizeof(T);
  for (std::int64_t j = 0; j < stack_; ++j)
    std::memcpy(dst + j * frame_size_, frame(std::max(g - (stack_ - 1) + j, first)), frame_bytes);
}

template <class T>
void ReplayMemory<T>::resize(Batch& out, std::int64_t batch) const {
  const auto n = static_cast<std::size_t>(batch);
  out.size = batch;
  out.obs.resize(n * static_cast<std::size_t>(observation_size()));
  out.next_obs.resize(n * static_cast<std::size_t>(observation_size()));
  out.action.resize(n * static_cast<std::size_t>(action_dim_));
  out.reward.resize(n);
  out.terminated.resize(n);
  out.index.resize(n);
}

template <class T>
void ReplayMemory<T>::validate_transition(std::int64_t t, std::int64_t previous_start) const {
  const std::int64_t s = t % capacity_;
  bool ok = first_[s] >= 0 && first_[s] <= start_[s] && start_[s] > previous_start &&
            start_[s] + 1 < frames_written_ && needed_from(t) >= first_held() &&
            std::isfinite(reward_[s]) && terminated_[s] <= 1;
  for (std::int64_t i = 0; i < action_dim_; ++i)
    ok = ok && std::isfinite(action_[s * action_dim_ + i]);
  if (!ok) throw Error("replay memory: corrupt checkpoint (transition " + std::to_string(t) + ")");
}

template class ReplayMemory<std::uint8_t>;
template class ReplayMemory<float>;

}  // namespace cdacn::agent
