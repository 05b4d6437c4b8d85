#pragma once
// The one line main() prints for a failure that is not a cdacn::Error: LibTorch's c10::Error
// (whose what() carries a backtrace of a few kilobytes: only the first line of its message is
// kept), an allocation failure (std::bad_alloc, or the CPU allocator's c10::Error) as "out of
// memory (...)", and any other exception as "unexpected failure: ...". Header-only, so a test
// can check the messages without the CLI.
#include <c10/util/Exception.h>

#include <exception>
#include <new>
#include <string>
#include <string_view>

namespace cdacn::cli {

// The first line of `text`, without trailing blanks.
inline std::string first_line(std::string_view text) {
  std::string line(text.substr(0, text.find('\n')));
  while (!line.empty() && (line.back() == ' ' || line.back() == '\r')) line.pop_back();
  return line;
}

inline std::string failure_message(const std::exception& e) {
  constexpr const char* kMemoryHint =
      " (a setting such as agent.replay_capacity, agent.batch_size or agent.features may ask "
      "for more memory than this machine has)";
  if (const auto* c10 = dynamic_cast<const c10::Error*>(&e)) {
    std::string line = first_line(c10->what_without_backtrace());
    // CAFFE_ENFORCE's "[enforce fail at alloc_cpu.cpp:75] err == 0. " says where, not what.
    if (line.rfind("[enforce fail at ", 0) == 0) {
      const auto dot = line.find("] ");
      const auto what = dot == std::string::npos ? dot : line.find(". ", dot);
      if (what != std::string::npos) line = line.substr(what + 2);
    }
    const bool memory = dynamic_cast<const c10::OutOfMemoryError*>(&e) != nullptr ||
                        line.find("can't allocate memory") != std::string::npos ||
                        line.find("not enough memory") != std::string::npos;
    if (memory) return "out of memory (" + line + ")" + kMemoryHint;
    return "LibTorch: " + line;
  }
  if (dynamic_cast<const std::bad_alloc*>(&e))
    return std::string("out of memory (") + e.what() + ")" + kMemoryHint;
  return "unexpected failure: " + first_line(e.what());
}

}  // namespace cdacn::cli
