// Is a message from the network fit to be stored? Every message that arrives is untrusted:
// these pure functions check sizes, ranges, finiteness and rigid poses BEFORE anything is
// stored or allocated from it. They do not log and do not throw; the caller (the daemon's
// handlers, SubmapReassembler::add) counts and logs the rejection it gets back.
// What they cannot know is checked by the caller: q/w sizes against the descriptor
// backend in use, who may speak for which robot id (transport::Origin), the allow-list.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "transport/transport.hpp"

namespace frame::transport {

// One enumerator a check; to_string() gives its stable name (logs, stats keys).
enum class WireCheck {
  robot_id,         // an id field (robot_id, requester, responder, peer_id): empty or too long
  robot_id_charset, // an id field has a byte outside A-Z a-z 0-9 _ -
  backend_name,     // descriptor backend name: empty, too long or outside A-Z a-z 0-9 _ - .
  string_length,    // a free-text field (version) too long or not printable ASCII
  batch_keyframes,  // DescriptorBatch: no keyframe, or more than max_batch_keyframes
  descriptor_size,  // q or w: empty or more values than max_q_floats / max_w_floats
  quantised,        // packed q or w: offset or step not finite, negative step, or a value beyond
                    // kMaxPackedMagnitude (core/descriptor/quantize.hpp)
  quaternion,       // KeyframeDescriptor.rotation: not finite or not of unit norm
  not_finite,       // a value that must be finite is NaN or infinite (q, w, metrics)
  pose,             // not a rigid, finite pose within range (frame::pose_problem)
  keyframe_index,   // a keyframe index out of range (negative, or beyond max_keyframe_index)
  radius,           // SubmapRequest.radius: not finite, <= 0 or beyond max_sphere_radius_m
  chunk_count,      // 0, beyond the chunks of the largest sphere, or inconsistent with total_points
  chunk_index,      // chunk >= chunk_count
  total_points,     // more points than max_sphere_points
  chunk_points,     // xyz not x y z triples, more than kMaxChunkPoints or than total_points
  scale,            // SubmapChunk.scale: not finite or outside the codec's steps for the radii allowed
  center,           // SubmapChunk.center: not finite or beyond any map
  status,           // MergeResult.status not one of merged | no_overlap | composed
  metric,           // a merge metric outside its range (rmse < 0, inlier_ratio outside 0..1)
  via,              // MergeResult.via: not a comma-separated list of ids, or too many hops
  self_reference,   // a robot merged with itself, or a request to oneself
  stamp,            // a time stamp not finite or outside 0..max_stamp_s
  keyframe_points,  // KeyframeMsg.xyz: not x y z triples, or more than max_keyframe_points
};

struct WireRejection {
  WireCheck check;
  double value;        // what was found (a size, a value, a byte, ...)
  double limit;        // the bound it broke (0 where the check is a rule, not a bound)
  const char* field = "";  // the field checked, e.g. "keyframes[].q" (static storage)
};

// Stable snake_case name of the check ("chunk_count").
const char* to_string(WireCheck check);
// A sentence for a log line: "chunk_count: 4294967295 chunks is more than the 64 of the
// largest sphere allowed (field chunk_count)".
std::string describe(const WireRejection& rejection);

// The bounds. Defaults are generous for every honest swarm and small enough that a
// forged message cannot make a daemon allocate much or store nonsense.
struct WireLimits {
  // bytes: config/SCHEMA.md's robot_id rule (1-64 chars of A-Z a-z 0-9 _ -).
  std::size_t max_id_length = 64;
  // bytes: backend names ("fourier") and versions ("0.1.0") are short identifiers.
  std::size_t max_text_length = 64;
  // keyframes a DescriptorBatch: config daemon.batch_size's upper bound (1..10000).
  std::size_t max_batch_keyframes = 10000;
  // floats in q: 4x the 64 of the fourier backend, room for another backend, while a
  // 10000-keyframe batch stays below 10 MiB of q.
  std::size_t max_q_floats = 256;
  // values in w: the 256 of fourier at its maximum of 128 sectors (2 profiles a sector), the
  // packed decoder's limit (kMaxPackedWDims).
  std::size_t max_w_floats = 256;
  // keyframe indices: 10 keyframes/s for 115 days; int32 indices on the wire are >= 0.
  int32_t max_keyframe_index = 100000000;
  // metres: config sphere.r's upper bound (0.5..500). Also bounds SubmapChunk.scale
  // (submap_scale(500) = 16 mm) and its centre (a map's extent plus this).
  float max_sphere_radius_m = 500.0f;
  // points a sphere reply: 5x config daemon.submap_max_points' default (200000) and 7x the
  // 147k points of a 500 m sphere of a full-resolution map (issue 9). 6 MiB of int16 xyz,
  // 64 chunks of kMaxChunkPoints: what one forged reply can make a requester store.
  uint32_t max_sphere_points = 1u << 20;
  // points a keyframe scan: twice a 128-beam x 2048-column scan (262144 points), room for
  // dual returns; 12 MiB of float xyz.
  uint32_t max_keyframe_points = 1u << 19;
  // hops in MergeResult.via: a composed chain through more robots than this is not kept.
  std::size_t max_via_hops = 16;
  // seconds since the epoch: year 2286. Replayed sequences stamp from 0 (times.txt).
  double max_stamp_s = 1.0e10;
};

// Chunks a sphere may take on the wire: max_sphere_points in chunks of kMaxChunkPoints.
uint32_t max_sphere_chunks(const WireLimits& limits);

// nullopt: the message may be stored. Otherwise the first check it fails.
std::optional<WireRejection> validate(const DescriptorBatch& m, const WireLimits& limits = {});
std::optional<WireRejection> validate(const Status& m, const WireLimits& limits = {});
std::optional<WireRejection> validate(const SubmapRequest& m, const WireLimits& limits = {});
std::optional<WireRejection> validate(const SubmapChunk& m, const WireLimits& limits = {});
std::optional<WireRejection> validate(const MergeResultMsg& m, const WireLimits& limits = {});
std::optional<WireRejection> validate(const KeyframeMsg& m, const WireLimits& limits = {});

// The building blocks, for callers with fields of their own (e.g. a robot id from a config).
std::optional<WireRejection> validate_robot_id(const std::string& id, const char* field,
                                               const WireLimits& limits = {});
std::optional<WireRejection> validate_pose(const Pose12& pose, const char* field);

}  // namespace frame::transport
