// Spherical submaps on the wire: points become int16 offsets from the sphere's centre at a
// scale chosen from the radius (1 mm up to 32 m, 2 mm up to 64 m, ...), split into chunks
// of a bounded number of points, each with a crc32 of its xyz. The reassembler collects the
// chunks of one request and decodes them back (error <= scale/2 a coordinate).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/common/types.hpp"
#include "transport/transport.hpp"
#include "transport/validate.hpp"

namespace frame::transport {

constexpr uint32_t kMaxChunkPoints = 16384;  // 96 KiB of xyz a chunk

// Metres per int16 step for a sphere of `radius` metres: 1 mm for r <= 32 m, then the
// smallest multiple of 1 mm that keeps every offset within +-32000.
float submap_scale(float radius);

// CRC-32 (IEEE 802.3, as zlib's crc32) of the little-endian bytes of xyz.
uint32_t chunk_crc32(const std::vector<int16_t>& xyz);

// Encodes the points of `cloud` (map frame) within `radius` of `center` (points farther out
// are dropped) into chunks of at most `max_points` points (clamped to 1..kMaxChunkPoints).
// An empty sphere still gives one chunk with no points, so that the requester learns it.
// requester/responder/request_id are copied from the request.
std::vector<SubmapChunk> encode_submap(const Cloud& cloud, const Eigen::Vector3d& center,
                                       float radius, const SubmapRequest& request,
                                       uint32_t max_points = kMaxChunkPoints);

// Approximate bytes on the wire: CDR payload + RTPS DATA/DATA_FRAG headers + UDP/IPv4.
std::size_t wire_bytes(const SubmapChunk& chunk);
std::size_t wire_bytes(const DescriptorBatch& batch);

// Collects the chunks of one request_id. Every chunk is checked with validate() (the
// limits given at construction) BEFORE anything is stored or allocated: a forged header
// (chunk_count 0xFFFFFFFF, total_points 0xFFFFFFFF, ...) is rejected, and what the first
// accepted chunk makes it allocate is bounded by max_sphere_chunks(limits). It does not
// know who sent a chunk: binding chunks to the responder and its participant is the
// caller's (daemon/submap_client.hpp).
class SubmapReassembler {
 public:
  enum class Add {
    accepted,      // new chunk, stored
    duplicate,     // a chunk with this index is already stored (ignored)
    other_request, // request_id (or requester/responder, once known) differs (ignored)
    invalid,       // fails validate(SubmapChunk) (sizes, ranges, finiteness; see
                   // last_rejection()): rejected before anything is stored
    bad_crc,       // crc32 does not match xyz (rejected)
    inconsistent,  // count/total/centre/scale differ from the first chunk, or more points
                   // than total (rejected)
  };

  explicit SubmapReassembler(uint32_t request_id, const WireLimits& limits = {})
      : request_id_(request_id), limits_(limits) {}

  Add add(const SubmapChunk& chunk);

  uint32_t request_id() const { return request_id_; }
  bool started() const { return chunk_count_ > 0; }
  // All chunks present and their points add up to total_points.
  bool complete() const;
  uint32_t chunk_count() const { return chunk_count_; }
  uint32_t chunks_received() const { return received_; }
  uint32_t total_points() const { return total_points_; }
  uint32_t points_received() const { return points_received_; }
  std::vector<uint32_t> missing_chunks() const;
  Eigen::Vector3d center() const { return center_; }
  float scale() const { return scale_; }
  uint32_t rejected() const { return rejected_; }
  // Why the last chunk returned Add::invalid (nullopt before any).
  const std::optional<WireRejection>& last_rejection() const { return last_rejection_; }

  // Points in the map frame, in chunk order (the chunks received so far when incomplete).
  Cloud points() const;

 private:
  uint32_t request_id_;
  WireLimits limits_;
  std::optional<WireRejection> last_rejection_;
  std::string requester_, responder_;
  uint32_t chunk_count_ = 0;
  uint32_t total_points_ = 0;
  Eigen::Vector3d center_ = Eigen::Vector3d::Zero();
  float scale_ = 0.0f;
  uint32_t received_ = 0;
  uint32_t points_received_ = 0;
  uint32_t rejected_ = 0;
  std::vector<std::vector<int16_t>> chunks_;
  std::vector<bool> have_;
};

}  // namespace frame::transport
