// Point-cloud files read from memory: KITTI .bin, PCD (ascii, binary, binary_compressed)
// and PLY (ascii, binary little/big endian). The header is validated by this parser before
// anything is allocated, and every allocation is bounded by the bytes actually present: a
// header that claims more points than the file holds is an error, never an allocation.
// No third-party reader sees the bytes, so a hostile or corrupt file cannot crash one.
//
// The memory entry points are what the fuzz targets (tests/fuzz/) call; load_cloud
// (sequence.hpp) reads the file with read_file_bounded and calls them.
#pragma once

#include "core/common/types.hpp"

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace frame {

// A PCD or PLY header (every line up to DATA / end_header) longer than this is not a header:
// real ones are a few hundred bytes, even with many fields and comments.
constexpr size_t kMaxPointHeaderBytes = 64 * 1024;
// A scan file larger than this is not a scan (a 128-beam LiDAR scan is under 50 MB); merged
// maps written by `frame merge --out` stay below it up to ~80 million points.
constexpr size_t kMaxCloudFileBytes = size_t{1} << 30;
// Fields a point may have (PCL's largest built-in point type, the 308-value VFH signature,
// is one field with COUNT 308), and bytes a point may take.
constexpr size_t kMaxPointFields = 256;
constexpr size_t kMaxFieldCount = 4096;
constexpr size_t kMaxPointBytes = 64 * 1024;
// LZF (PCD binary_compressed) produces at most 264 bytes from a 3-byte back-reference: a
// declared uncompressed size beyond 88x the compressed bytes present cannot be real, and
// none beyond kMaxCloudFileBytes is accepted.
constexpr size_t kMaxLzfExpansion = 88;

// Each throws InputError "<name>: <what is wrong>" (with ":<line>" for text formats).
// Non-finite points are dropped, never returned.
Cloud parse_kitti_bin(std::string_view bytes, const std::string& name);
Cloud parse_pcd(std::string_view bytes, const std::string& name);
Cloud parse_ply(std::string_view bytes, const std::string& name);

// The whole file, refusing one larger than max_bytes (InputError naming the file).
std::string read_file_bounded(const std::string& path, size_t max_bytes);
// The same into `buffer`, which is grown and never zeroed: a loader reusing one buffer a
// thread writes no new pages a file (a fresh string was a zeroing pass and its page faults
// on every scan). The view is valid until the buffer's next use.
std::string_view read_file_bounded(const std::string& path, size_t max_bytes, std::vector<char>& buffer);

}  // namespace frame
