// The allocator policy of FRAME's programs (core/common/memory_policy.hpp): a merge-size
// buffer that is freed stays in the process for the next one, instead of going back to the
// kernel and being faulted in again.
#include "core/common/memory_policy.hpp"

#include <gtest/gtest.h>
#include <malloc.h>

#include <cstdlib>
#include <cstring>

namespace {

// A buffer of `bytes`, written so that its pages are real, then freed; the compiler may not
// drop the pair.
void use_and_free(size_t bytes) {
  void* p = std::malloc(bytes);
  ASSERT_NE(p, nullptr);
  std::memset(p, 1, bytes);
  asm volatile("" : : "r"(p) : "memory");
  std::free(p);
}

TEST(MemoryPolicy, AFreedMergeSizeBufferStaysInTheHeapForTheNext) {
  ASSERT_TRUE(frame::retain_freed_memory());
  const size_t bytes = size_t{16} << 20;  // a 25 m sphere's points and voxel grid
  static_assert(size_t{16} << 20 < frame::kMmapThresholdBytes, "the block must be a heap block");
  use_and_free(bytes);
  const struct mallinfo2 after_free = mallinfo2();
  // Kept: free heap bytes for the next buffer, none of it a mapping of its own. With glibc's
  // defaults the block is a mapping (the threshold starts at 128 KB) returned when freed.
  EXPECT_GE(after_free.fordblks, bytes);
  EXPECT_EQ(after_free.hblkhd, 0u);
  // The next buffer of that size takes those bytes: the heap does not grow for it.
  void* p = std::malloc(bytes);
  ASSERT_NE(p, nullptr);
  const struct mallinfo2 in_use = mallinfo2();
  EXPECT_EQ(in_use.arena, after_free.arena);
  EXPECT_EQ(in_use.hblkhd, 0u);
  std::free(p);
}

}  // namespace
