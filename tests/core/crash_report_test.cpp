// core/crash_report.hpp: the line a crashing process writes (signal, last iteration), its
// stack after it, and the process still dying of the signal.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <string>

#include "core/crash_report.hpp"

namespace cdacn {
namespace {

// Forks a child that installs the report, records `iteration` (or nothing when negative) and
// raises `signo`; returns what it wrote on stderr and its wait status.
std::pair<std::string, int> crash_child(int signo, std::int64_t iteration) {
  int pipe_fds[2];
  EXPECT_EQ(pipe(pipe_fds), 0);
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(pipe_fds[1], STDERR_FILENO);
    close(pipe_fds[0]);
    install_crash_report("crash-test");
    if (iteration >= 0) crash_report_progress(iteration);
    std::raise(signo);
    _exit(0);  // not reached
  }
  close(pipe_fds[1]);
  std::string text;
  char buf[4096];
  for (ssize_t n; (n = read(pipe_fds[0], buf, sizeof buf)) > 0;) text.append(buf, n);
  close(pipe_fds[0]);
  int st = 0;
  waitpid(pid, &st, 0);
  return {text, st};
}

TEST(CrashReport, NamesTheSignalAndTheIterationThenTheStackAndStillDiesOfIt) {
  const auto [text, st] = crash_child(SIGABRT, 1734);
  ASSERT_TRUE(WIFSIGNALED(st)) << text;
  EXPECT_EQ(WTERMSIG(st), SIGABRT);
  const std::string first = text.substr(0, text.find('\n'));
  EXPECT_EQ(first,
            "crash-test: crashed with SIGABRT (signal 6) after iteration 1734; the stack "
            "follows");
  // backtrace_symbols_fd: one line per frame after the first line, this test binary among them.
  const std::string rest = text.substr(first.size() + 1);
  EXPECT_GE(std::count(rest.begin(), rest.end(), '\n'), 3) << text;
  EXPECT_NE(rest.find("crash_report_test"), std::string::npos) << text;
}

TEST(CrashReport, BeforeAnyIterationAndAnotherSignal) {
  const auto [text, st] = crash_child(SIGSEGV, -1);
  ASSERT_TRUE(WIFSIGNALED(st)) << text;
  EXPECT_EQ(WTERMSIG(st), SIGSEGV);
  EXPECT_EQ(text.substr(0, text.find('\n')),
            "crash-test: crashed with SIGSEGV (signal 11) before the first iteration; the stack "
            "follows");
}

TEST(CrashReport, TheLineFitsAnyBufferAndWritesLargeIterations) {
  const auto [text, st] = crash_child(SIGBUS, 9'000'000'000'000LL);
  EXPECT_TRUE(WIFSIGNALED(st) && WTERMSIG(st) == SIGBUS);
  EXPECT_NE(text.find("after iteration 9000000000000; "), std::string::npos) << text;
  char small[12];
  crash_report_line(SIGABRT, small, sizeof small);  // cut, never past the buffer
  EXPECT_EQ(std::string(small), "cdacn: cras");
}

}  // namespace
}  // namespace cdacn
