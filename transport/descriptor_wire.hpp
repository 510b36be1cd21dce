// Keyframe descriptors on the wire (transport/messages.hpp's KeyframeDescriptorMsg): what a
// daemon broadcasts of each keyframe, and how a received one becomes a KeyframeDescriptor.
//
// Broadcast: the keyframe id, its pose and q quantised (core/descriptor/quantize.hpp), 108 B a
// keyframe with the fourier backend's 64-dimension q, from 1268 B with float q, float w and a
// double 3x4 pose. w (240 floats, 960 B) is needed only for the few candidate pairs a merge
// fits: it travels packed with the sphere of that keyframe (SubmapChunk.w_*, chunk 0).
//
// The pose: the merge uses it for the first guess (initial_transform) and for the peer's path
// under T12 (core/verify/free_space), both tolerant to millimetres. A float translation
// alone would lose 6 cm a coordinate at 10^6 m from the map origin; from the batch's origin
// (its first keyframe, in double) a float keeps a batch of 10 km of path to 1 mm. A float
// unit quaternion keeps the rotation to 1e-7 rad. The decoder re-normalises it.
//
// decode_keyframe() expects a message validate() accepted (transport/validate.hpp checks the
// codes' header, the quaternion's norm and the pose's range); q's size against the backend
// is the caller's (the daemon's).
#pragma once

#include <cstddef>
#include <vector>

#include "core/common/types.hpp"
#include "core/descriptor/quantize.hpp"
#include "transport/messages.hpp"

namespace frame::transport {

// A float unit quaternion's norm may differ from 1 by this much: the sender normalises in
// double and rounds each coordinate to float (error ~1e-7); anything beyond 1e-3 is not a
// rotation (kRotationTolerance's bound on R R^T - I, core/common/pose_check.hpp).
constexpr double kQuaternionNormTolerance = 1.0e-3;

// The keyframes as one batch's keyframes, positions from `origin` (robot_id, batch and
// backend are the caller's). origin: the first keyframe's translation (zero when empty).
DescriptorBatch encode_descriptor_batch(const std::vector<KeyframeDescriptor>& keyframes);

// One received keyframe: id, pose, q decoded; d.w empty (it comes with a sphere).
KeyframeDescriptor decode_keyframe(const DescriptorBatch& batch, const KeyframeDescriptorMsg& k);

// The pose alone (origin + position, quaternion), for tools that show where keyframes are.
Pose decode_pose(const DescriptorBatch& batch, const KeyframeDescriptorMsg& k);

// What a peer's daemon holds of these keyframes after the wire: encoded in batches of
// batch_size and decoded (w empty); and a w after its trip with a sphere. For benches and
// tests that merge what the daemon would merge.
std::vector<KeyframeDescriptor> as_received(const std::vector<KeyframeDescriptor>& keyframes, std::size_t batch_size = 10);
std::vector<float> w_as_received(const std::vector<float>& w);

// w of the sphere's keyframe on chunk 0 of a reply; read back from a received chunk.
void attach_w(SubmapChunk& chunk, const std::vector<float>& w);
PackedW packed_w_of(const SubmapChunk& chunk);

}  // namespace frame::transport
