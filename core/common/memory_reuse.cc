#include "core/common/memory_reuse.h"

#include <malloc.h>

#include <cstdlib>

namespace meshae {

bool ConfigureMemoryReuse(const MemoryReuseOptions& options) {
  if (std::getenv("MALLOC_MMAP_THRESHOLD_") != nullptr || std::getenv("MALLOC_TRIM_THRESHOLD_") != nullptr ||
      std::getenv("GLIBC_TUNABLES") != nullptr) {
    return false;
  }
  // Setting either turns glibc's dynamic adjustment of both off, so both are set.
  const bool mmap_set = mallopt(M_MMAP_THRESHOLD, static_cast<int>(options.mmap_threshold_bytes)) == 1;
  const bool trim_set = mallopt(M_TRIM_THRESHOLD, static_cast<int>(options.trim_threshold_bytes)) == 1;
  return mmap_set && trim_set;
}

}  // namespace meshae
