// ConfigureMemoryReuse: it sets glibc's thresholds, leaves them to the environment when that names them, and a
// freed large block is handed out again from the heap (no fresh mapping) once it is on.
#include "core/common/memory_reuse.h"

#include <malloc.h>
#include <stdlib.h>

#include <cstdlib>
#include <cstring>

#include <gtest/gtest.h>

namespace meshae {
namespace {

TEST(MemoryReuseTest, TheEnvironmentWins) {
  ASSERT_EQ(setenv("MALLOC_TRIM_THRESHOLD_", "131072", 1), 0);
  EXPECT_FALSE(ConfigureMemoryReuse());
  ASSERT_EQ(unsetenv("MALLOC_TRIM_THRESHOLD_"), 0);
  ASSERT_EQ(setenv("GLIBC_TUNABLES", "glibc.malloc.trim_threshold=131072", 1), 0);
  EXPECT_FALSE(ConfigureMemoryReuse());
  ASSERT_EQ(unsetenv("GLIBC_TUNABLES"), 0);
}

TEST(MemoryReuseTest, LargeBlocksComeFromTheHeapAndStayThere) {
  if (std::getenv("MALLOC_MMAP_THRESHOLD_") != nullptr || std::getenv("MALLOC_TRIM_THRESHOLD_") != nullptr) {
    GTEST_SKIP() << "the environment sets malloc's thresholds";
  }
  ASSERT_TRUE(ConfigureMemoryReuse());
  constexpr size_t kBytes = size_t{16} << 20;  // above glibc's default mmap threshold (128 KiB)
  const struct mallinfo2 before = mallinfo2();
  char* block = static_cast<char*>(std::malloc(kBytes));
  ASSERT_NE(block, nullptr);
  std::memset(block, 1, kBytes);
  const struct mallinfo2 during = mallinfo2();
  EXPECT_EQ(during.hblkhd, before.hblkhd) << "a 16 MiB block was mapped on its own instead of taken from the heap";
  std::free(block);
  const struct mallinfo2 after = mallinfo2();
  EXPECT_GE(after.arena, during.arena) << "the heap gave the freed block back to the kernel";
}

}  // namespace
}  // namespace meshae
