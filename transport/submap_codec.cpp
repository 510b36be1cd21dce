#include "transport/submap_codec.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace frame::transport {
namespace {

constexpr int32_t kMaxOffset = 32000;

const std::array<uint32_t, 256>& crc_table() {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? (0xEDB88320u ^ (c >> 1)) : (c >> 1);
      t[i] = c;
    }
    return t;
  }();
  return table;
}

std::size_t cdr_string(std::size_t offset, const std::string& s) {
  offset = (offset + 3) & ~std::size_t{3};
  return offset + 4 + s.size() + 1;
}

std::size_t align(std::size_t offset, std::size_t a) { return (offset + a - 1) & ~(a - 1); }

// RTPS overhead of one sample of `payload` bytes: UDP/IPv4 (28) + RTPS header (20) +
// INFO_TS (12) + DATA (24) or, above one datagram, DATA_FRAG (36) per 64000-byte fragment.
std::size_t rtps_overhead(std::size_t payload) {
  constexpr std::size_t kFrag = 64000;
  if (payload <= kFrag) return 28 + 20 + 12 + 24;
  const std::size_t frags = (payload + kFrag - 1) / kFrag;
  return frags * (28 + 20 + 12 + 36);
}

}  // namespace

float submap_scale(float radius) {
  if (!(radius > 32.0f)) return 0.001f;
  const double steps = std::ceil(static_cast<double>(radius) / 32.0);
  return static_cast<float>(0.001 * steps);
}

uint32_t chunk_crc32(const std::vector<int16_t>& xyz) {
  const auto& table = crc_table();
  uint32_t c = 0xFFFFFFFFu;
  for (int16_t v : xyz) {
    const auto u = static_cast<uint16_t>(v);
    const uint8_t bytes[2] = {static_cast<uint8_t>(u & 0xFF), static_cast<uint8_t>(u >> 8)};
    for (uint8_t b : bytes) c = table[(c ^ b) & 0xFFu] ^ (c >> 8);
  }
  return c ^ 0xFFFFFFFFu;
}

std::vector<SubmapChunk> encode_submap(const Cloud& cloud, const Eigen::Vector3d& center,
                                       float radius, const SubmapRequest& request,
                                       uint32_t max_points) {
  max_points = std::clamp<uint32_t>(max_points, 1, kMaxChunkPoints);
  const float scale = submap_scale(radius);
  const double inv = 1.0 / static_cast<double>(scale);
  const double r2 = static_cast<double>(radius) * static_cast<double>(radius);

  std::vector<int16_t> all;
  all.reserve(cloud.size() * 3);
  for (const auto& p : cloud) {
    const Eigen::Vector3d d = p.cast<double>() - center;
    if (!(d.squaredNorm() <= r2)) continue;  // also drops NaN points
    std::array<int16_t, 3> q{};
    bool ok = true;
    for (int k = 0; k < 3; ++k) {
      const long v = std::lround(d[k] * inv);
      if (v < -kMaxOffset || v > kMaxOffset) { ok = false; break; }
      q[k] = static_cast<int16_t>(v);
    }
    if (!ok) continue;
    all.insert(all.end(), q.begin(), q.end());
  }
  const auto total = static_cast<uint32_t>(all.size() / 3);
  const uint32_t count = std::max<uint32_t>(1, (total + max_points - 1) / max_points);

  std::vector<SubmapChunk> chunks(count);
  for (uint32_t i = 0; i < count; ++i) {
    SubmapChunk& c = chunks[i];
    c.requester = request.requester;
    c.responder = request.responder;
    c.request_id = request.request_id;
    c.chunk = i;
    c.chunk_count = count;
    c.total_points = total;
    c.center = {center.x(), center.y(), center.z()};
    c.scale = scale;
    const std::size_t begin = std::size_t{i} * max_points * 3;
    const std::size_t end = std::min(all.size(), begin + std::size_t{max_points} * 3);
    c.xyz.assign(all.begin() + static_cast<std::ptrdiff_t>(begin),
                 all.begin() + static_cast<std::ptrdiff_t>(end));
    c.crc32 = chunk_crc32(c.xyz);
  }
  return chunks;
}

std::size_t wire_bytes(const SubmapChunk& c) {
  std::size_t o = 0;
  o = cdr_string(o, c.requester);
  o = cdr_string(o, c.responder);
  o = align(o, 4) + 4 * 4;        // request_id, chunk, chunk_count, total_points
  o = align(o, 8) + 3 * 8;        // center
  o = align(o, 4) + 4;            // scale
  o = align(o, 4) + 4 + 2 * c.xyz.size();
  o = align(o, 4) + 4;            // crc32
  o += 4;                         // encapsulation header
  return o + rtps_overhead(o);
}

std::size_t wire_bytes(const DescriptorBatch& b) {
  std::size_t o = 0;
  o = cdr_string(o, b.robot_id);
  o = align(o, 4) + 4;
  o = cdr_string(o, b.backend);
  o = align(o, 4) + 4;
  for (const auto& k : b.keyframes) {
    o = align(o, 4) + 4;
    o = align(o, 8) + 12 * 8;
    o = align(o, 4) + 4 + 4 * k.q.size();
    o = align(o, 4) + 4 + 4 * k.w.size();
  }
  o += 4;
  return o + rtps_overhead(o);
}

SubmapReassembler::Add SubmapReassembler::add(const SubmapChunk& c) {
  if (c.request_id != request_id_) return Add::other_request;
  if (started() && (c.requester != requester_ || c.responder != responder_))
    return Add::other_request;
  // Before anything below allocates from the header (chunks_.assign(chunk_count_)).
  if (auto r = validate(c, limits_)) {
    last_rejection_ = r;
    ++rejected_;
    return Add::invalid;
  }
  if (chunk_crc32(c.xyz) != c.crc32) { ++rejected_; return Add::bad_crc; }
  const Eigen::Vector3d ctr(c.center[0], c.center[1], c.center[2]);
  if (!started()) {
    requester_ = c.requester;
    responder_ = c.responder;
    chunk_count_ = c.chunk_count;
    total_points_ = c.total_points;
    center_ = ctr;
    scale_ = c.scale;
    chunks_.assign(chunk_count_, {});
    have_.assign(chunk_count_, false);
  } else if (c.chunk_count != chunk_count_ || c.total_points != total_points_ ||
             ctr != center_ || c.scale != scale_) {
    ++rejected_;
    return Add::inconsistent;
  }
  if (have_[c.chunk]) return Add::duplicate;
  const auto n = static_cast<uint32_t>(c.xyz.size() / 3);
  if (points_received_ + n > total_points_) { ++rejected_; return Add::inconsistent; }
  chunks_[c.chunk] = c.xyz;
  have_[c.chunk] = true;
  ++received_;
  points_received_ += n;
  return Add::accepted;
}

bool SubmapReassembler::complete() const {
  return started() && received_ == chunk_count_ && points_received_ == total_points_;
}

std::vector<uint32_t> SubmapReassembler::missing_chunks() const {
  std::vector<uint32_t> out;
  for (uint32_t i = 0; i < chunk_count_; ++i)
    if (!have_[i]) out.push_back(i);
  return out;
}

Cloud SubmapReassembler::points() const {
  Cloud out;
  out.reserve(points_received_);
  const double s = scale_;
  for (const auto& xyz : chunks_) {
    for (std::size_t i = 0; i + 2 < xyz.size(); i += 3) {
      out.emplace_back(static_cast<float>(center_.x() + s * xyz[i]),
                       static_cast<float>(center_.y() + s * xyz[i + 1]),
                       static_cast<float>(center_.z() + s * xyz[i + 2]));
    }
  }
  return out;
}

}  // namespace frame::transport
