#include "transport/descriptor_wire.hpp"

#include <Eigen/Geometry>

#include <algorithm>

namespace frame::transport {

DescriptorBatch encode_descriptor_batch(const std::vector<KeyframeDescriptor>& keyframes) {
  DescriptorBatch b;
  const Eigen::Vector3d origin =
      keyframes.empty() ? Eigen::Vector3d::Zero() : Eigen::Vector3d(keyframes.front().T_map_sensor.translation());
  b.origin = {origin.x(), origin.y(), origin.z()};
  b.keyframes.reserve(keyframes.size());
  for (const KeyframeDescriptor& kd : keyframes) {
    KeyframeDescriptorMsg m;
    m.keyframe = kd.keyframe;
    const Eigen::Vector3d p = kd.T_map_sensor.translation() - origin;
    m.position = {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())};
    Eigen::Quaterniond r(kd.T_map_sensor.linear());
    r.normalize();
    if (r.w() < 0) r.coeffs() = -r.coeffs();  // one of the two signs, so equal poses encode equally
    m.rotation = {static_cast<float>(r.x()), static_cast<float>(r.y()), static_cast<float>(r.z()),
                  static_cast<float>(r.w())};
    PackedQ q = pack_q(kd.d.q);
    m.q_offset = q.offset;
    m.q_step = q.step;
    m.q_codes = std::move(q.codes);
    b.keyframes.push_back(std::move(m));
  }
  return b;
}

Pose decode_pose(const DescriptorBatch& batch, const KeyframeDescriptorMsg& k) {
  Pose T = Pose::Identity();
  const Eigen::Quaterniond r(k.rotation[3], k.rotation[0], k.rotation[1], k.rotation[2]);
  T.linear() = r.normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(batch.origin[0], batch.origin[1], batch.origin[2]) +
                    Eigen::Vector3d(k.position[0], k.position[1], k.position[2]);
  return T;
}

KeyframeDescriptor decode_keyframe(const DescriptorBatch& batch, const KeyframeDescriptorMsg& k) {
  KeyframeDescriptor d;
  d.keyframe = k.keyframe;
  d.T_map_sensor = decode_pose(batch, k);
  PackedQ q;
  q.offset = k.q_offset;
  q.step = k.q_step;
  q.codes = k.q_codes;
  d.d.q = unpack_q(q).values;  // empty when the header is bad (validate() refused it before)
  return d;
}

std::vector<KeyframeDescriptor> as_received(const std::vector<KeyframeDescriptor>& keyframes, std::size_t batch_size) {
  batch_size = std::max<std::size_t>(1, batch_size);
  std::vector<KeyframeDescriptor> out;
  out.reserve(keyframes.size());
  for (std::size_t i = 0; i < keyframes.size(); i += batch_size) {
    const std::size_t end = std::min(keyframes.size(), i + batch_size);
    const DescriptorBatch b = encode_descriptor_batch({keyframes.begin() + i, keyframes.begin() + end});
    for (const auto& k : b.keyframes) out.push_back(decode_keyframe(b, k));
  }
  return out;
}

std::vector<float> w_as_received(const std::vector<float>& w) { return unpack_w(pack_w(w)).values; }

void attach_w(SubmapChunk& chunk, const std::vector<float>& w) {
  PackedW p = pack_w(w);
  chunk.w_offset = p.offset;
  chunk.w_step = p.step;
  chunk.w_codes = std::move(p.codes);
}

PackedW packed_w_of(const SubmapChunk& chunk) {
  PackedW p;
  p.offset = chunk.w_offset;
  p.step = chunk.w_step;
  p.codes = chunk.w_codes;
  return p;
}

}  // namespace frame::transport
