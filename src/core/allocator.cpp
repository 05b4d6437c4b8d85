#include "core/allocator.hpp"

#include <malloc.h>

namespace cdacn {

bool keep_freed_memory() {
  // Both are needed: measured on a pixel run (200 iterations, 2 threads), the trim threshold
  // alone made it 3.3x slower than the defaults and the mmap threshold alone 1.9x slower
  // (setting either one switches off glibc's adaptive thresholds), both together 2.3x faster.
  constexpr int kMmapThreshold = 32 << 20;  // DEFAULT_MMAP_THRESHOLD_MAX on 64-bit glibc
  constexpr int kTrimThreshold = 1 << 30;
  const bool mmap_ok = mallopt(M_MMAP_THRESHOLD, kMmapThreshold) == 1;
  const bool trim_ok = mallopt(M_TRIM_THRESHOLD, kTrimThreshold) == 1;
  return mmap_ok && trim_ok;
}

}  // namespace cdacn
