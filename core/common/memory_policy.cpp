#include "core/common/memory_policy.hpp"

#include <malloc.h>

namespace frame {

bool retain_freed_memory() {
  // Setting the trim threshold alone would also fix the mmap threshold at its 128 KB start
  // (glibc then stops adapting it): every block above 128 KB would be mapped and unmapped.
  // Both are set, the mmap threshold first.
  const bool mmap_ok = mallopt(M_MMAP_THRESHOLD, static_cast<int>(kMmapThresholdBytes)) == 1;
  const bool trim_ok = mallopt(M_TRIM_THRESHOLD, static_cast<int>(kTrimThresholdBytes)) == 1;
  return mmap_ok && trim_ok;
}

}  // namespace frame
