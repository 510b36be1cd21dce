#include "transport/validate.hpp"

#include <cmath>
#include <cstdio>
#include <vector>

#include "core/common/pose_check.hpp"
#include "core/descriptor/quantize.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/submap_codec.hpp"

namespace frame::transport {
namespace {

using R = std::optional<WireRejection>;

R reject(WireCheck c, double value, double limit, const char* field) {
  return WireRejection{c, value, limit, field};
}

bool id_char(unsigned char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
}

R check_backend_name(const std::string& s, const char* field, const WireLimits& l) {
  if (s.empty() || s.size() > l.max_text_length)
    return reject(WireCheck::backend_name, static_cast<double>(s.size()),
                  static_cast<double>(l.max_text_length), field);
  for (unsigned char c : s)
    if (!id_char(c) && c != '.') return reject(WireCheck::backend_name, c, 0, field);
  return std::nullopt;
}

R check_text(const std::string& s, const char* field, const WireLimits& l) {
  if (s.size() > l.max_text_length)
    return reject(WireCheck::string_length, static_cast<double>(s.size()),
                  static_cast<double>(l.max_text_length), field);
  for (unsigned char c : s)
    if (c < 0x20 || c > 0x7e) return reject(WireCheck::string_length, c, 0, field);
  return std::nullopt;
}

R check_stamp(double t, const char* field, const WireLimits& l) {
  if (!(std::isfinite(t) && t >= 0.0 && t <= l.max_stamp_s))
    return reject(WireCheck::stamp, t, l.max_stamp_s, field);
  return std::nullopt;
}

// A packed vector (value = offset + step * code): its size, then its header as
// core/descriptor/quantize's decoder checks it. Every byte code is in range by its type.
using PackedCheck = std::optional<UnpackError> (*)(float, float, std::size_t, std::size_t);
R check_packed(PackedCheck check, float offset, float step, std::size_t n, std::size_t max, const char* field) {
  if (n == 0 || n > max)
    return reject(WireCheck::descriptor_size, static_cast<double>(n), static_cast<double>(max), field);
  if (const auto e = check(offset, step, n, 0)) {
    if (e->check == UnpackCheck::dims)
      return reject(WireCheck::descriptor_size, e->value, e->limit, field);
    return reject(WireCheck::quantised, e->value, e->limit, field);
  }
  return std::nullopt;
}

R check_keyframe(int32_t k, const char* field, const WireLimits& l, int32_t min = 0) {
  if (k < min || k > l.max_keyframe_index)
    return reject(WireCheck::keyframe_index, k, l.max_keyframe_index, field);
  return std::nullopt;
}

R check_finite(double x, const char* field) {
  if (!std::isfinite(x)) return reject(WireCheck::not_finite, x, 0, field);
  return std::nullopt;
}

}  // namespace

const char* to_string(WireCheck c) {
  switch (c) {
    case WireCheck::robot_id: return "robot_id";
    case WireCheck::robot_id_charset: return "robot_id_charset";
    case WireCheck::backend_name: return "backend_name";
    case WireCheck::string_length: return "string_length";
    case WireCheck::batch_keyframes: return "batch_keyframes";
    case WireCheck::descriptor_size: return "descriptor_size";
    case WireCheck::quantised: return "quantised";
    case WireCheck::quaternion: return "quaternion";
    case WireCheck::not_finite: return "not_finite";
    case WireCheck::pose: return "pose";
    case WireCheck::keyframe_index: return "keyframe_index";
    case WireCheck::radius: return "radius";
    case WireCheck::chunk_count: return "chunk_count";
    case WireCheck::chunk_index: return "chunk_index";
    case WireCheck::total_points: return "total_points";
    case WireCheck::chunk_points: return "chunk_points";
    case WireCheck::scale: return "scale";
    case WireCheck::center: return "center";
    case WireCheck::status: return "status";
    case WireCheck::metric: return "metric";
    case WireCheck::via: return "via";
    case WireCheck::self_reference: return "self_reference";
    case WireCheck::stamp: return "stamp";
    case WireCheck::keyframe_points: return "keyframe_points";
  }
  return "unknown";
}

std::string describe(const WireRejection& r) {
  auto num = [](double x) {
    char buf[48];
    // Integers (sizes, counts, indices) in full: 4294967295, not 4.29e+09.
    if (std::isfinite(x) && x == std::floor(x) && std::abs(x) < 1e15) std::snprintf(buf, sizeof buf, "%.0f", x);
    else std::snprintf(buf, sizeof buf, "%.6g", x);
    return std::string(buf);
  };
  const std::string v = num(r.value), lim = num(r.limit);
  std::string what;
  switch (r.check) {
    case WireCheck::robot_id:
      what = v + " bytes, not an id of 1.." + lim + " bytes";
      break;
    case WireCheck::robot_id_charset: what = "byte " + v + " is not one of A-Z a-z 0-9 _ -"; break;
    case WireCheck::backend_name:
      what = r.limit == 0 ? "byte " + v + " is not one of A-Z a-z 0-9 _ - ."
                          : v + " bytes (allowed 1.." + lim + ")";
      break;
    case WireCheck::string_length:
      what = r.limit == 0 ? "byte " + v + " is not printable ASCII" : v + " bytes (allowed 0.." + lim + ")";
      break;
    case WireCheck::batch_keyframes: what = v + " keyframes (allowed 1.." + lim + ")"; break;
    case WireCheck::descriptor_size: what = v + " values (allowed 1.." + lim + ")"; break;
    case WireCheck::quantised: what = "offset or step " + v + " (allowed: finite, step >= 0, values within +-" + lim + ")"; break;
    case WireCheck::quaternion:
      what = "rotation norm " + v + " is not 1 (tolerance " + lim + ")";
      break;
    case WireCheck::not_finite: what = "value " + v + " is not finite"; break;
    case WireCheck::pose:
      if (!std::isfinite(r.value)) what = "the pose is not finite (" + v + ")";
      else if (r.limit == kRotationTolerance)
        what = "the 3x3 part is not a rotation (deviation " + v + " > " + lim + ")";
      else what = "translation " + v + " m is beyond " + lim + " m";
      break;
    case WireCheck::keyframe_index: what = "keyframe " + v + " outside 0.." + lim; break;
    case WireCheck::radius: what = "radius " + v + " m outside (0, " + lim + "] m"; break;
    case WireCheck::chunk_count:
      what = v + " chunks for its total_points: at most " + lim + " (one a point, " +
             std::to_string(kMaxChunkPoints) + " points a chunk for the largest sphere), at least total/" +
             std::to_string(kMaxChunkPoints);
      break;
    case WireCheck::chunk_index: what = "chunk " + v + " of " + lim; break;
    case WireCheck::total_points: what = v + " points in the sphere (allowed 0.." + lim + ")"; break;
    case WireCheck::chunk_points: what = v + " int16 values (allowed: x y z triples, at most " + lim + " points)"; break;
    case WireCheck::scale: what = "scale " + v + " m outside 0.001.." + lim + " m"; break;
    case WireCheck::center: what = "centre coordinate " + v + " m (allowed |c| <= " + lim + " m)"; break;
    case WireCheck::status: what = "not one of merged, no_overlap, composed"; break;
    case WireCheck::metric: what = "value " + v + " outside its range (limit " + lim + ")"; break;
    case WireCheck::via: what = v + " (allowed: comma-separated ids, at most " + lim + " hops)"; break;
    case WireCheck::self_reference: what = "names the same robot twice"; break;
    case WireCheck::stamp: what = "stamp " + v + " s outside 0.." + lim + " s"; break;
    case WireCheck::keyframe_points:
      what = v + " floats (allowed: x y z triples, at most " + lim + " points)";
      break;
  }
  std::string out = to_string(r.check);
  out += ": ";
  out += what;
  if (r.field && *r.field) {
    out += " (field ";
    out += r.field;
    out += ")";
  }
  return out;
}

uint32_t max_sphere_chunks(const WireLimits& l) {
  const uint64_t n = (uint64_t{l.max_sphere_points} + kMaxChunkPoints - 1) / kMaxChunkPoints;
  return static_cast<uint32_t>(std::max<uint64_t>(1, n));
}

R validate_robot_id(const std::string& id, const char* field, const WireLimits& l) {
  if (id.empty() || id.size() > l.max_id_length)
    return reject(WireCheck::robot_id, static_cast<double>(id.size()), static_cast<double>(l.max_id_length), field);
  for (unsigned char c : id)
    if (!id_char(c)) return reject(WireCheck::robot_id_charset, c, 0, field);
  return std::nullopt;
}

R validate_pose(const Pose12& p, const char* field) {
  Pose T = Pose::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = p[static_cast<std::size_t>(4 * r + c)];
  const auto problem = pose_problem(T);
  if (!problem) return std::nullopt;
  switch (*problem) {
    case PoseProblem::not_finite:
      for (double x : p)
        if (!std::isfinite(x)) return reject(WireCheck::pose, x, 0, field);
      return reject(WireCheck::pose, std::nan(""), 0, field);
    case PoseProblem::not_rotation: {
      const Eigen::Matrix3d R3 = T.linear();
      const double dev = std::max((R3 * R3.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(),
                                  std::abs(R3.determinant() - 1.0));
      return reject(WireCheck::pose, dev, kRotationTolerance, field);
    }
    case PoseProblem::translation_too_large:
      return reject(WireCheck::pose, T.translation().cwiseAbs().maxCoeff(), kMaxPoseTranslationM, field);
  }
  return reject(WireCheck::pose, 0, 0, field);
}

R validate(const DescriptorBatch& m, const WireLimits& l) {
  if (auto r = validate_robot_id(m.robot_id, "robot_id", l)) return r;
  if (auto r = check_backend_name(m.backend, "backend", l)) return r;
  if (m.keyframes.empty() || m.keyframes.size() > l.max_batch_keyframes)
    return reject(WireCheck::batch_keyframes, static_cast<double>(m.keyframes.size()),
                  static_cast<double>(l.max_batch_keyframes), "keyframes");
  for (double c : m.origin)
    if (!(std::isfinite(c) && std::abs(c) <= kMaxPoseTranslationM))
      return reject(WireCheck::pose, c, kMaxPoseTranslationM, "origin");
  for (const auto& k : m.keyframes) {
    if (auto r = check_keyframe(k.keyframe, "keyframes[].keyframe", l)) return r;
    for (float x : k.position)
      if (!std::isfinite(x)) return reject(WireCheck::pose, x, 0, "keyframes[].position");
    double norm2 = 0.0;
    for (float x : k.rotation) {
      if (!std::isfinite(x)) return reject(WireCheck::quaternion, x, kQuaternionNormTolerance, "keyframes[].rotation");
      norm2 += static_cast<double>(x) * x;
    }
    if (std::abs(std::sqrt(norm2) - 1.0) > kQuaternionNormTolerance)
      return reject(WireCheck::quaternion, std::sqrt(norm2), kQuaternionNormTolerance, "keyframes[].rotation");
    const Eigen::Vector3d t = decode_pose(m, k).translation();
    if (t.cwiseAbs().maxCoeff() > kMaxPoseTranslationM)
      return reject(WireCheck::pose, t.cwiseAbs().maxCoeff(), kMaxPoseTranslationM, "keyframes[].position");
    if (auto r = check_packed(&check_packed_q, k.q_offset, k.q_step, k.q_codes.size(), l.max_q_floats, "keyframes[].q_codes")) return r;
  }
  return std::nullopt;
}

R validate(const Status& m, const WireLimits& l) {
  if (auto r = validate_robot_id(m.robot_id, "robot_id", l)) return r;
  if (auto r = check_text(m.version, "version", l)) return r;
  if (auto r = check_backend_name(m.descriptor_backend, "descriptor_backend", l)) return r;
  if (auto r = check_stamp(m.stamp, "stamp", l)) return r;
  return std::nullopt;
}

R validate(const SubmapRequest& m, const WireLimits& l) {
  if (auto r = validate_robot_id(m.requester, "requester", l)) return r;
  if (auto r = validate_robot_id(m.responder, "responder", l)) return r;
  if (m.requester == m.responder) return reject(WireCheck::self_reference, 0, 0, "responder");
  if (auto r = check_keyframe(m.keyframe, "keyframe", l)) return r;
  if (!(std::isfinite(m.radius) && m.radius > 0.0f && m.radius <= l.max_sphere_radius_m))
    return reject(WireCheck::radius, m.radius, l.max_sphere_radius_m, "radius");
  return std::nullopt;
}

R validate(const SubmapChunk& m, const WireLimits& l) {
  if (auto r = validate_robot_id(m.requester, "requester", l)) return r;
  if (auto r = validate_robot_id(m.responder, "responder", l)) return r;
  if (m.requester == m.responder) return reject(WireCheck::self_reference, 0, 0, "responder");
  if (m.total_points > l.max_sphere_points)
    return reject(WireCheck::total_points, m.total_points, l.max_sphere_points, "total_points");
  // The encoder sends max(1, ceil(total / n)) chunks of n <= kMaxChunkPoints points: at
  // least ceil(total / kMaxChunkPoints), at most one a point (one for an empty sphere).
  const uint64_t min_chunks = std::max<uint64_t>(1, (uint64_t{m.total_points} + kMaxChunkPoints - 1) / kMaxChunkPoints);
  const uint64_t max_chunks = std::min<uint64_t>(max_sphere_chunks(l), std::max<uint32_t>(1, m.total_points));
  if (m.chunk_count < min_chunks || m.chunk_count > max_chunks)
    return reject(WireCheck::chunk_count, m.chunk_count, static_cast<double>(max_chunks), "chunk_count");
  if (m.chunk >= m.chunk_count) return reject(WireCheck::chunk_index, m.chunk, m.chunk_count, "chunk");
  const std::size_t n = m.xyz.size() / 3;
  if (m.xyz.size() % 3 != 0 || n > kMaxChunkPoints || n > m.total_points)
    return reject(WireCheck::chunk_points, static_cast<double>(m.xyz.size()),
                  std::min<double>(kMaxChunkPoints, m.total_points), "xyz");
  const double max_scale = submap_scale(l.max_sphere_radius_m);
  if (!(std::isfinite(m.scale) && m.scale >= 0.001f && m.scale <= max_scale))
    return reject(WireCheck::scale, m.scale, max_scale, "scale");
  const double max_center = kMaxPoseTranslationM + l.max_sphere_radius_m;
  for (double c : m.center)
    if (!(std::isfinite(c) && std::abs(c) <= max_center)) return reject(WireCheck::center, c, max_center, "center");
  // w: the sphere keyframe's, on chunk 0 only (empty on the others, and from a responder
  // that has none to give).
  if (m.chunk != 0 && !m.w_codes.empty())
    return reject(WireCheck::descriptor_size, static_cast<double>(m.w_codes.size()), 0, "w_codes");
  if (!m.w_codes.empty())
    if (auto r = check_packed(&check_packed_w, m.w_offset, m.w_step, m.w_codes.size(), l.max_w_floats, "w_codes")) return r;
  return std::nullopt;
}

R validate(const MergeResultMsg& m, const WireLimits& l) {
  if (auto r = validate_robot_id(m.robot_id, "robot_id", l)) return r;
  if (auto r = validate_robot_id(m.peer_id, "peer_id", l)) return r;
  if (m.robot_id == m.peer_id) return reject(WireCheck::self_reference, 0, 0, "peer_id");
  const bool composed = m.status == "composed";
  if (m.status != "merged" && m.status != "no_overlap" && !composed)
    return reject(WireCheck::status, static_cast<double>(m.status.size()), 0, "status");
  if (auto r = validate_pose(m.T_own_peer, "T_own_peer")) return r;
  // -1: no keyframe pair (no_overlap, composed results).
  if (auto r = check_keyframe(m.own_keyframe, "own_keyframe", l, -1)) return r;
  if (auto r = check_keyframe(m.peer_keyframe, "peer_keyframe", l, -1)) return r;
  if (auto r = check_finite(m.fitness, "fitness")) return r;
  if (auto r = check_finite(m.rmse_m, "rmse_m")) return r;
  if (auto r = check_finite(m.inlier_ratio, "inlier_ratio")) return r;
  if (auto r = check_finite(m.min_eigenvalue, "min_eigenvalue")) return r;
  if (m.fitness < 0.0) return reject(WireCheck::metric, m.fitness, 0, "fitness");
  if (m.rmse_m < 0.0) return reject(WireCheck::metric, m.rmse_m, 0, "rmse_m");
  if (m.inlier_ratio < 0.0 || m.inlier_ratio > 1.0) return reject(WireCheck::metric, m.inlier_ratio, 1, "inlier_ratio");
  if (auto r = check_stamp(m.stamp, "stamp", l)) return r;
  // via: "" for a direct result; for a composed one the robots it went through, "a,b".
  if (m.via.size() > l.max_via_hops * (l.max_id_length + 1))
    return reject(WireCheck::via, static_cast<double>(m.via.size()), static_cast<double>(l.max_via_hops), "via");
  if (composed && m.via.empty()) return reject(WireCheck::via, 0, static_cast<double>(l.max_via_hops), "via");
  if (!composed && !m.via.empty()) return reject(WireCheck::via, static_cast<double>(m.via.size()), 0, "via");
  if (composed) {
    std::size_t hops = 0, begin = 0;
    for (;;) {
      const std::size_t end = m.via.find(',', begin);
      const std::string id = m.via.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
      if (++hops > l.max_via_hops) return reject(WireCheck::via, static_cast<double>(hops), static_cast<double>(l.max_via_hops), "via");
      if (auto r = validate_robot_id(id, "via", l)) return reject(WireCheck::via, r->value, r->limit, "via");
      if (end == std::string::npos) break;
      begin = end + 1;
    }
  }
  return std::nullopt;
}

R validate(const KeyframeMsg& m, const WireLimits& l) {
  if (auto r = validate_robot_id(m.robot_id, "robot_id", l)) return r;
  if (auto r = check_keyframe(m.keyframe, "keyframe", l)) return r;
  if (auto r = validate_pose(m.pose, "pose")) return r;
  if (auto r = check_stamp(m.stamp, "stamp", l)) return r;
  // NaN points are allowed: organised scans mark missing returns with them, and the scan
  // pipeline drops them; only the size is checked here.
  if (m.xyz.size() % 3 != 0 || m.xyz.size() / 3 > l.max_keyframe_points)
    return reject(WireCheck::keyframe_points, static_cast<double>(m.xyz.size()), l.max_keyframe_points, "xyz");
  return std::nullopt;
}

}  // namespace frame::transport
