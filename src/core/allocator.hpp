#pragma once
// glibc malloc settings for a process that allocates and frees tensors of 0.1-15 MB every
// iteration (conv activations, im2col buffers, gradients).
//
// With glibc's defaults such blocks are either mmap()ed and unmapped on free, or returned to
// the kernel by trimming the heap top, so every iteration page-faults its working set in
// again, and much of a pixel training iteration was kernel time (docs/benchmarks.md, "Profile",
// has the figures). Keeping freed memory in the process avoids that. It changes no result,
// only where freed memory goes.
namespace cdacn {

// Sets M_MMAP_THRESHOLD to its maximum (32 MiB: smaller blocks come from the heap) and
// M_TRIM_THRESHOLD to 1 GiB (freed heap memory is kept for reuse). Idempotent; returns false
// if the C library rejected a setting (then the defaults stay, which is only slower).
bool keep_freed_memory();

}  // namespace cdacn
