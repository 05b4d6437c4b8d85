#include "core/allocator.hpp"

#include <malloc.h>

namespace cdacn {

bool keep_freed_memory() {
  // Both are needed: setting either one alone switches off glibc's adaptive thresholds and was
  // slower than the defaults on a pixel run (docs/benchmarks.md, "Profile").
  constexpr int kMmapThreshold = 32 << 20;  // DEFAULT_MMAP_THRESHOLD_MAX on 64-bit glibc
  constexpr int kTrimThreshold = 1 << 30;
  const bool mmap_ok = mallopt(M_MMAP_THRESHOLD, kMmapThreshold) == 1;
  const bool trim_ok = mallopt(M_TRIM_THRESHOLD, kTrimThreshold) == 1;
  return mmap_ok && trim_ok;
}

}  // namespace cdacn
