// Spherical submaps on the wire.
//
// A reply is split into chunks of at most kMaxChunkPoints points, each with a crc32 of its
// payload. The points are offsets from the sphere's centre in units of `scale` (1 mm up to
// 32 m, 2 mm up to 64 m, ...; submap_scale()). The IDL's SubmapChunk.xyz (sequence<short>)
// carries one of two payloads, told apart by total_points (the same in every chunk):
//
//  - total_points < kMinCodedPoints: raw, three int16 offsets a point (6 B a point).
//  - otherwise coded: xyz holds bytes, two a short (byte 2i is the low byte of xyz[i]),
//    zero-padded to a multiple of three shorts (6 bytes):
//      u8 coding (SphereCoding), u8 step (quantisation step in scale units, >= 2),
//      LEB128 varint n (points in this chunk, 1..kMaxChunkPoints), then the body:
//      bitpack      u8 bits (1..15), then 3n zigzag(q) of `bits` bits each, LSB first
//      quant_zstd   a zstd frame of 3n int16 q, in the order given
//      delta_zstd   a zstd frame of 3n zigzag varint deltas of q from the previous point
//                   (the first from 0), points in Morton order
//      morton_zstd  a zstd frame of n varint deltas of the 48-bit Morton code of q + 2^15
//                   (ascending; the first from 0)
//    where q = round(offset / step) per axis (error <= step / 2 a coordinate) and
//    |q * step| <= 32000 scale units. The encoder quantises at voxel / kStepsPerVoxel of
//    the voxel the points were thinned to, and falls back to bitpack when a coding would
//    not beat it: bitpack at step >= 2 is at most 15 bits an axis, so a coded chunk is
//    never larger than the raw one (what validate(SubmapChunk) allows).
// morton_zstd is the default: on the balm merges and the KITTI pairs (bench/bench_bytes.cpp,
// merges run on the decoded spheres) it took the fewest bytes (about 1.6 B a point at v/8,
// delta_zstd 1.7, quant_zstd 3.6, bitpack 3.8, raw 6) at the raw spheres' accuracy. Sorted
// points make the entropy coder's job: the sphere is an octree walked in Morton order, and
// a delta of Morton codes is the path from one occupied cell to the next. The decoder
// accepts every coding.
//
// The decoder treats the payload as hostile: every count, size and the zstd frame's
// declared content size are checked against what the header allows before anything is
// allocated, and a frame must decode to exactly that size (no bomb).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/common/types.hpp"
#include "core/descriptor/quantize.hpp"
#include "transport/transport.hpp"
#include "transport/validate.hpp"

namespace frame::transport {

constexpr uint32_t kMaxChunkPoints = 16384;  // 96 KiB of raw xyz a chunk

// Spheres of fewer points are sent raw: a coded header would not fit in the 6 bytes a
// point that validate(SubmapChunk) allows a chunk (and they are useless to a merge anyway).
constexpr uint32_t kMinCodedPoints = 16;

// Quantisation step = voxel / kStepsPerVoxel: error <= voxel / 16 a coordinate (16 mm at
// the 0.25 m the replies are thinned to), a tenth of GICP's 0.3 m correspondence distance
// and below the 2 cm the balm poses agree to. bench/bench_bytes.cpp measured 4, 8 and 16.
constexpr int kStepsPerVoxel = 8;

// zstd level: 3 encodes a 25 m sphere in a few ms on the responder (bench/bench_bytes.cpp
// times it against level 19).
constexpr int kZstdLevel = 3;

enum class SphereCoding : uint8_t {
  bitpack = 1,
  quant_zstd = 2,
  delta_zstd = 3,
  morton_zstd = 4,
};
const char* to_string(SphereCoding c);

struct SubmapCoding {
  double voxel_m = 0.0;  // voxel the points were thinned to (0: unknown, step = 2 scale units)
  int steps_per_voxel = kStepsPerVoxel;
  SphereCoding coding = SphereCoding::morton_zstd;
  int zstd_level = kZstdLevel;
};

// Metres per int16 step for a sphere of `radius` metres: 1 mm for r <= 32 m, then the
// smallest multiple of 1 mm that keeps every offset within +-32000.
float submap_scale(float radius);

// The quantisation step of a coded sphere, in scale units (2..255).
int coded_step_units(float radius, const SubmapCoding& coding);

// CRC-32 (IEEE 802.3, as zlib's crc32) of the little-endian bytes of xyz.
uint32_t chunk_crc32(const std::vector<int16_t>& xyz);

// Encodes the points of `cloud` (map frame) within `radius` of `center` (points farther out
// are dropped) into chunks of at most `max_points` points (clamped to 1..kMaxChunkPoints).
// An empty sphere still gives one chunk with no points, so that the requester learns it.
// requester/responder/request_id are copied from the request.
std::vector<SubmapChunk> encode_submap(const Cloud& cloud, const Eigen::Vector3d& center,
                                       float radius, const SubmapRequest& request,
                                       uint32_t max_points = kMaxChunkPoints,
                                       const SubmapCoding& coding = {});

// Approximate bytes on the wire: CDR payload + RTPS DATA/DATA_FRAG headers + UDP/IPv4.
std::size_t wire_bytes(const SubmapChunk& chunk);
std::size_t wire_bytes(const DescriptorBatch& batch);

// Bytes one reply of these points (already thinned, to voxel_m) and the keyframe's w costs
// on the wire: every chunk's wire_bytes, coded as a daemon codes it. `frame merge` reports
// it, so that it counts what the daemon would send (daemon/sphere_server.hpp thins the same
// way and attaches w the same way).
std::size_t submap_wire_bytes(const Cloud& points, const Eigen::Vector3d& center, float radius,
                              double voxel_m, const std::vector<float>& w = {});

// Bytes a daemon broadcasts for these keyframes: DescriptorBatch messages of batch_size
// keyframes (config daemon.batch_size), encoded as the daemon encodes them
// (encode_descriptor_batch, transport/descriptor_wire.hpp), counted by wire_bytes(DescriptorBatch).
std::size_t descriptor_wire_bytes(const std::vector<KeyframeDescriptor>& keyframes, std::size_t batch_size = 10);

// Why a coded payload was refused.
enum class PayloadCheck {
  header,       // shorter than its header, or an unknown coding
  step,         // step < 2 scale units
  count,        // n is 0, above kMaxChunkPoints, or more than the sphere still lacks
  bits,         // bitpack bits outside 1..15
  truncated,    // the body is longer than the payload
  frame,        // not one zstd frame with a declared content size, or it does not decode
  frame_size,   // the declared content size is not what n points can take (bomb)
  body,         // a varint is malformed, or the body does not end where it should
  range,        // a decoded offset is beyond 32000 scale units, or a Morton code beyond 48 bits
  padding,      // bytes after the body other than the zero padding
};
const char* to_string(PayloadCheck c);

struct PayloadError {
  PayloadCheck check;
  double value;  // what was seen
  double limit;  // the bound it broke
};

// Decodes one chunk's payload to int16 offsets in scale units, three a point, for a sphere
// of `total_points` of which at most `max_points` may still come. Raw payloads (total below
// kMinCodedPoints) are returned as they are. Exposed for the bench and the fuzz target.
struct DecodedChunk {
  std::vector<int16_t> xyz;
  std::optional<PayloadError> error;
};
DecodedChunk decode_chunk_payload(const std::vector<int16_t>& payload, uint32_t total_points,
                                  uint32_t max_points);

// Collects the chunks of one request_id. Every chunk is checked with validate() (the
// limits given at construction) BEFORE anything is stored or allocated: a forged header
// (chunk_count 0xFFFFFFFF, total_points 0xFFFFFFFF, ...) is rejected, and what the first
// accepted chunk makes it allocate is bounded by max_sphere_chunks(limits). Its payload is
// then decoded (decode_chunk_payload). It does not know who sent a chunk: binding chunks to
// the responder and its participant is the caller's (daemon/submap_client.hpp).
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
    bad_payload,   // the coded payload does not decode (see last_payload_error())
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
  // Why the last chunk returned Add::bad_payload (nullopt before any).
  const std::optional<PayloadError>& last_payload_error() const { return last_payload_error_; }

  // Points in the map frame, in chunk order (the chunks received so far when incomplete).
  Cloud points() const;
  // The responder's w of the sphere's keyframe, as chunk 0 carried it (no codes before
  // chunk 0, or when the responder sent none); validate() checked its header.
  const PackedW& w() const { return w_; }

 private:
  uint32_t request_id_;
  WireLimits limits_;
  std::optional<WireRejection> last_rejection_;
  std::optional<PayloadError> last_payload_error_;
  std::string requester_, responder_;
  uint32_t chunk_count_ = 0;
  uint32_t total_points_ = 0;
  Eigen::Vector3d center_ = Eigen::Vector3d::Zero();
  float scale_ = 0.0f;
  uint32_t received_ = 0;
  uint32_t points_received_ = 0;
  uint32_t rejected_ = 0;
  std::vector<std::vector<int16_t>> chunks_;  // decoded offsets in scale units
  std::vector<bool> have_;
  PackedW w_;
};

}  // namespace frame::transport
