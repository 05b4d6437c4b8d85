// The two replay memories the agent uses, compiled once here (the header declares them
// extern): uint8 84x84 pixel frames and float low-dimensional states.
#include "agent/replay_memory.hpp"

namespace cdacn::agent {

template class ReplayMemory<std::uint8_t>;
template class ReplayMemory<float>;

}  // namespace cdacn::agent
