// How FRAME's programs keep the memory they free.
//
// A merge makes and drops buffers of 1-30 MB by the dozen: the 25 m spheres (300-450k map
// points), their voxel grids, GICP's per-point state, the scans of a load. glibc serves a
// block above its mmap threshold (128 KB at start, raised as such blocks are freed, at most
// 32 MB) with a mapping of its own and returns it to the kernel when freed, and it trims the
// heap's free top above its trim threshold: the next buffer's pages are then faulted in and
// zeroed again, one fault a 4 KB page: with glibc's defaults about a quarter of `frame
// merge`'s CPU time on a balm split is system time, most of it those faults.
// retain_freed_memory() keeps freed blocks of up to kMmapThresholdBytes in the heap and up to
// kTrimThresholdBytes of free heap top for the next buffer.
#pragma once

#include <cstddef>

namespace frame {

// Blocks below this come from the heap and are reused when freed: glibc's own ceiling for
// its adaptive threshold, so the largest merge buffers are reused as they are.
constexpr size_t kMmapThresholdBytes = size_t{32} << 20;
// Free heap top kept for the next buffers: about what one merge's transient buffers take on
// balm (its peak resident set is 135-150 MB, of which the two maps hold about 60 MB). A
// daemon holds at most this much above what it uses.
constexpr size_t kTrimThresholdBytes = size_t{64} << 20;

// Sets glibc's mmap and trim thresholds to the above (mallopt). Call it first thing in main(),
// before any thread exists. Returns false where the allocator refused (then its defaults stay).
bool retain_freed_memory();

}  // namespace frame
