// Keeping freed memory in the process for reuse instead of handing it back to the kernel at once.
//
// Why: glibc's malloc serves blocks above its mmap threshold (dynamic, at most 32 MiB) with fresh mappings and
// gives the free space at the top of its heaps back (trim threshold), so a training step that allocates and frees
// the same tensors every time faults their pages in again. How much that costs depends on the host: on the AMD
// EPYC VM of 2026-12-15 fresh pages were expensive, and reusing the heap made the distance loss on a 5k-vertex
// template many times faster per step (a float32 DiffusionNet train step somewhat faster, a bfloat16 one within
// the noise); on the earlier Intel VMs the same settings made no visible difference (docs/benchmarks.md, "Distance
// loss (L2) and memory reuse"). The cost: a process keeps up to trim_threshold_bytes of freed heap.
#pragma once

#include <cstddef>

namespace meshae {

struct MemoryReuseOptions {
  size_t mmap_threshold_bytes = size_t{32} << 20;  // glibc's largest: blocks up to this come from the heap
  size_t trim_threshold_bytes = size_t{1} << 30;   // free heap top kept up to this
};

// Sets glibc's thresholds (mallopt), unless the environment already sets them (MALLOC_MMAP_THRESHOLD_,
// MALLOC_TRIM_THRESHOLD_, GLIBC_TUNABLES), which then win. Returns whether it changed anything. Call once, early.
bool ConfigureMemoryReuse(const MemoryReuseOptions& options = {});

}  // namespace meshae
