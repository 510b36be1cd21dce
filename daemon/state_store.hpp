// The daemon's persisted state in `state_dir`, so that a restart resumes instead of
// starting over (a SLAM input cannot replay what it already sent):
//
//   results.json   the own results, peers and merge history (Daemon::state_json()), read
//                  back at start: the results are published again, the history continues.
//   keyframes.bin  a binary snapshot of the own keyframes (index, pose, q, w) and of the
//                  voxel map's centroids; re-inserting the centroids into a VoxelMap of the
//                  same voxel size rebuilds the same voxels.
//
// Pure functions plus files, no threads. Everything read is validated as if it came from
// the network: a file that is corrupt, truncated or written by another robot / descriptor
// backend / voxel size is moved aside (NAME.corrupt-<UTC time>), reported, and never
// trusted; a single bad result inside an otherwise sound results.json is dropped with a
// reason. Writes are atomic (write_file_atomic: temporary file in the same directory, fsync,
// rename, fsync of the directory), so a kill at any instant leaves the old file or the new one.
//
// keyframes.bin, little-endian (format version 1):
//   header  magic "FRAMEKF\0" (8) | u32 version | u16 len + robot id | u16 len + backend
//           | u32 q_dim | u32 w_dim | f64 voxel_m | u64 keyframes | u64 points
//           | u8 has_sensor, i32 beams, f64 vfov_min_deg, f64 vfov_max_deg, f64 max_range_m,
//             u8 estimated | u64 payload_bytes | u32 payload_crc32 | u32 header_crc32
//           (header_crc32 covers every header byte before it)
//   payload per keyframe: i32 index, f64[12] pose (3x4 row-major), f32[q_dim], f32[w_dim];
//           then per point: f32 x, y, z
//   The CRCs are CRC-32 (IEEE 802.3, as zlib's crc32).
#pragma once

#include "core/common/types.hpp"
#include "core/io/atomic_file.hpp"  // write_file_atomic: how every state file is written
#include "core/descriptor/descriptor.hpp"
#include "daemon/daemon.hpp"
#include "transport/transport.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace frame::daemon {

inline constexpr const char* kResultsFile = "results.json";
inline constexpr const char* kSnapshotFile = "keyframes.bin";
inline constexpr uint32_t kSnapshotVersion = 1;
// Longest robot id accepted (config/SCHEMA.md: 1-64 chars).
inline constexpr size_t kMaxIdLength = 64;
// Longest descriptor identity accepted: the backend's name and the parameters its
// descriptors depend on (descriptor_identity()).
inline constexpr size_t kMaxBackendLength = 256;
// No descriptor vector is larger than this (the default backend: q 64, w 240 floats);
// a header claiming more is corrupt, not a future backend.
inline constexpr uint32_t kMaxDescriptorDim = 65536;
// Map points beyond this (m) are corrupt values, as kMaxPoseTranslationM for poses.
inline constexpr float kMaxPointCoordinateM = 1.0e6f;

enum class LoadStatus { absent, loaded, moved_aside };
enum class LoadProblem { none, truncated, bad_magic, bad_version, bad_crc, other_robot, other_backend, other_voxel,
                         bad_value, bad_json };
const char* to_string(LoadStatus s);
const char* to_string(LoadProblem p);

struct LoadReport {
  LoadStatus status = LoadStatus::absent;
  LoadProblem problem = LoadProblem::none;
  std::string file;      // the path read
  std::string moved_to;  // where a rejected file went ("" when not moved)
  std::string detail;    // a sentence about the problem, for the log
  // Entries of a loaded results.json that were dropped, each "peer X: reason".
  std::vector<std::string> dropped;
};

// What keyframes.bin holds.
struct Snapshot {
  std::string robot_id;
  std::string backend;        // descriptor_identity() of the backend the descriptors came from
  double voxel_m = 0.1;       // the voxel map's voxel size
  std::vector<KeyframeDescriptor> keyframes;  // keyframe k has index k
  Cloud map_points;           // VoxelMap::points(): one centroid a voxel
  std::optional<SensorInfo> sensor;  // the sensor the descriptors were computed with
};

// What restored descriptors must have been computed with to be comparable with new ones:
// the backend's name and the descriptor parameters (sectors, rows, band, ranges). Two
// configs that differ here produce descriptors of another size or meaning.
std::string descriptor_identity(const std::string& backend_name, const DescriptorConfig& c);

// The byte image of a snapshot (what save_snapshot writes). Throws std::invalid_argument
// when the snapshot cannot be read back (ids too long, q/w sizes differ between keyframes,
// an index that is not its position).
std::string encode_snapshot(const Snapshot& s);

// Writes dir/keyframes.bin atomically. Throws std::runtime_error on an I/O failure.
void save_snapshot(const std::string& dir, const Snapshot& s);

// Reads dir/keyframes.bin; `backend_name` is compared with the snapshot's backend field as
// is (the daemon passes descriptor_identity()). Every allocation is bounded by the file's real size before it
// is made. A file that fails any check is moved aside and `out` is left empty.
LoadReport load_snapshot(const std::string& dir, const std::string& robot_id, const std::string& backend_name,
                         double map_voxel_m, Snapshot* out);

// Reads dir/results.json (the shape of Daemon::state_json()): the own current results and,
// when `history` is given, the merge history. A file that is not JSON of that shape or was
// written by another robot is moved aside; a result that is not finite, not a rigid pose,
// of an unknown status or about another robot is dropped (report.dropped).
LoadReport load_results(const std::string& dir, const std::string& robot_id,
                        std::vector<transport::MergeResultMsg>* results, std::vector<MergeRecord>* history = nullptr);

// Removes the temporary files a killed writer left in dir (NAME.tmp.* of the state files).
// Returns how many were removed.
size_t remove_stale_temporaries(const std::string& dir);

// CRC-32 (IEEE 802.3, as zlib's crc32) of n bytes.
uint32_t crc32_bytes(const void* data, size_t n, uint32_t crc = 0);

}  // namespace frame::daemon
