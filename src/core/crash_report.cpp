#include "core/crash_report.hpp"

#include <execinfo.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstring>

namespace cdacn {

namespace {

constexpr int kCrashSignals[] = {SIGSEGV, SIGABRT, SIGBUS, SIGFPE, SIGILL};
const char* g_program = "cdacn";
std::atomic<std::int64_t> g_iteration{-1};
static_assert(std::atomic<std::int64_t>::is_always_lock_free);

// Async-signal-safe appends (no allocation, no locale): the handler may run inside malloc.
struct Line {
  char* out;
  int size, used = 0;
  void add(const char* s) {
    while (*s && used + 1 < size) out[used++] = *s++;
    out[used] = '\0';
  }
  void add(std::int64_t v) {
    char digits[24];
    int n = 0;
    const bool negative = v < 0;
    std::uint64_t u = negative ? 0 - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
    do digits[n++] = static_cast<char>('0' + u % 10);
    while ((u /= 10) != 0);
    if (negative) add("-");
    while (n > 0 && used + 1 < size) out[used++] = digits[--n];
    out[used] = '\0';
  }
};

extern "C" void on_crash(int signo) {
  // First back to the default actions: a crash inside this handler (a stack too broken to walk)
  // then ends the process instead of entering the handler again.
  for (const int s : kCrashSignals) std::signal(s, SIG_DFL);
  char text[256];
  crash_report_line(signo, text, sizeof text);
  [[maybe_unused]] ssize_t n = write(STDERR_FILENO, text, std::strlen(text));
  void* frames[64];
  backtrace_symbols_fd(frames, backtrace(frames, 64), STDERR_FILENO);
  std::raise(signo);
}

}  // namespace

const char* crash_report_line(int signo, char* buffer, int size) {
  Line l{buffer, size};
  l.add(g_program);
  l.add(": crashed with SIG");
  const char* name = sigabbrev_np(signo);
  l.add(name ? name : "?");
  l.add(" (signal ");
  l.add(static_cast<std::int64_t>(signo));
  const std::int64_t at = g_iteration.load(std::memory_order_relaxed);
  if (at < 0) {
    l.add(") before the first iteration");
  } else {
    l.add(") after iteration ");
    l.add(at);
  }
  l.add("; the stack follows\n");
  return buffer;
}

void crash_report_progress(std::int64_t iteration) {
  g_iteration.store(iteration, std::memory_order_relaxed);
}

void install_crash_report(const char* program) {
  g_program = program;
  // backtrace() loads libgcc on its first call, which allocates: done here, not in a crash.
  void* frame[1];
  backtrace(frame, 1);
  struct sigaction sa {};
  sa.sa_handler = on_crash;
  sigemptyset(&sa.sa_mask);
  for (const int s : kCrashSignals) sigaction(s, &sa, nullptr);
}

}  // namespace cdacn
