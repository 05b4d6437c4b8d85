#pragma once
// What a crashing `cdacn train` leaves in its log (docs/training.md, "When a run crashes"). A
// crash (SIGSEGV, SIGABRT from glibc's heap checks, SIGBUS, SIGFPE, SIGILL) otherwise ends the
// log at the last evaluation line with nothing to say where it happened: the handler writes one
// line naming the signal and the last finished iteration, then the stack, and re-raises the
// signal, so the process still dies of it (a backend sees the signal, grid/status.hpp).
#include <cstdint>

namespace cdacn {

// Installs the handler for the signals above; `program` (kept, not copied: a literal) heads the
// line, e.g. "cdacn train". Idempotent.
void install_crash_report(const char* program);

// The last iteration finished, for the line (a relaxed store: callable every iteration).
void crash_report_progress(std::int64_t iteration);

// The line the handler writes first, as a string (for tests and the docs):
// "<program>: crashed with SIG<NAME> (signal N) after iteration I; the stack follows".
// Before any crash_report_progress call: "... before the first iteration; ...".
const char* crash_report_line(int signo, char* buffer, int size);

}  // namespace cdacn
