#include "transport/submap_codec.hpp"

#include "transport/descriptor_wire.hpp"

#include <zstd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numeric>

namespace frame::transport {
namespace {

constexpr int32_t kMaxOffset = 32000;
constexpr int kMinStepUnits = 2;   // keeps bitpack within 15 bits an axis
constexpr int kMaxStepUnits = 255;
constexpr int kMaxBits = 15;
constexpr uint32_t kMortonBias = 1u << 15;
constexpr uint64_t kMortonLimit = uint64_t{1} << 48;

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

// ---- integer coding helpers -----------------------------------------------------------

using Bytes = std::vector<uint8_t>;
using Q = std::array<int32_t, 3>;  // quantised offset, step units

uint32_t zigzag(int32_t v) { return (static_cast<uint32_t>(v) << 1) ^ static_cast<uint32_t>(v >> 31); }
int32_t unzigzag(uint32_t u) { return static_cast<int32_t>(u >> 1) ^ -static_cast<int32_t>(u & 1u); }

void put_varint(Bytes& out, uint64_t v) {
  while (v >= 0x80) {
    out.push_back(static_cast<uint8_t>(v | 0x80));
    v >>= 7;
  }
  out.push_back(static_cast<uint8_t>(v));
}

// At most max_bytes bytes; false when malformed or longer.
bool get_varint(const uint8_t*& p, const uint8_t* end, int max_bytes, uint64_t& v) {
  v = 0;
  for (int i = 0; i < max_bytes; ++i) {
    if (p == end) return false;
    const uint8_t b = *p++;
    v |= static_cast<uint64_t>(b & 0x7F) << (7 * i);
    if (!(b & 0x80)) return true;
  }
  return false;
}

uint64_t spread3(uint32_t x) {  // 16 bits -> every third of 48
  uint64_t v = x & 0xFFFF;
  v = (v | (v << 16)) & 0x0000FF0000FFull;
  v = (v | (v << 8)) & 0x00F00F00F00Full;
  v = (v | (v << 4)) & 0x0C30C30C30C3ull;
  v = (v | (v << 2)) & 0x249249249249ull;
  return v;
}

uint32_t compact3(uint64_t v) {
  v &= 0x249249249249ull;
  v = (v | (v >> 2)) & 0x0C30C30C30C3ull;
  v = (v | (v >> 4)) & 0x00F00F00F00Full;
  v = (v | (v >> 8)) & 0x0000FF0000FFull;
  v = (v | (v >> 16)) & 0xFFFFull;
  return static_cast<uint32_t>(v);
}

uint64_t morton(const Q& q) {
  return spread3(static_cast<uint32_t>(q[0] + static_cast<int32_t>(kMortonBias))) |
         (spread3(static_cast<uint32_t>(q[1] + static_cast<int32_t>(kMortonBias))) << 1) |
         (spread3(static_cast<uint32_t>(q[2] + static_cast<int32_t>(kMortonBias))) << 2);
}

Q unmorton(uint64_t m) {
  return {static_cast<int32_t>(compact3(m)) - static_cast<int32_t>(kMortonBias),
          static_cast<int32_t>(compact3(m >> 1)) - static_cast<int32_t>(kMortonBias),
          static_cast<int32_t>(compact3(m >> 2)) - static_cast<int32_t>(kMortonBias)};
}

Bytes zstd_compress(const Bytes& in, int level) {
  Bytes out(ZSTD_compressBound(in.size()));
  const std::size_t n = ZSTD_compress(out.data(), out.size(), in.data(), in.size(), level);
  if (ZSTD_isError(n)) return {};
  out.resize(n);
  return out;
}

// ---- the body of one chunk --------------------------------------------------------------

Bytes body_bitpack(const std::vector<Q>& q) {
  uint32_t top = 0;
  for (const auto& p : q)
    for (int32_t v : p) top = std::max(top, zigzag(v));
  int bits = 1;
  while (bits < kMaxBits && (top >> bits) != 0) ++bits;
  Bytes out{static_cast<uint8_t>(bits)};
  uint64_t acc = 0;
  int have = 0;
  for (const auto& p : q)
    for (int32_t v : p) {
      acc |= static_cast<uint64_t>(zigzag(v)) << have;
      have += bits;
      while (have >= 8) {
        out.push_back(static_cast<uint8_t>(acc));
        acc >>= 8;
        have -= 8;
      }
    }
  if (have > 0) out.push_back(static_cast<uint8_t>(acc));
  return out;
}

Bytes body_coded(SphereCoding coding, const std::vector<Q>& q, int level) {
  Bytes raw;
  if (coding == SphereCoding::quant_zstd) {
    raw.reserve(q.size() * 6);
    for (const auto& p : q)
      for (int32_t v : p) {
        const auto u = static_cast<uint16_t>(static_cast<int16_t>(v));
        raw.push_back(static_cast<uint8_t>(u & 0xFF));
        raw.push_back(static_cast<uint8_t>(u >> 8));
      }
  } else if (coding == SphereCoding::delta_zstd) {
    Q prev{0, 0, 0};
    for (const auto& p : q) {
      for (int k = 0; k < 3; ++k) put_varint(raw, zigzag(p[k] - prev[k]));
      prev = p;
    }
  } else {
    uint64_t prev = 0;
    for (const auto& p : q) {
      const uint64_t m = morton(p);
      put_varint(raw, m - prev);
      prev = m;
    }
  }
  return zstd_compress(raw, level);
}

// Sizes a zstd body of n points may decode to.
std::pair<std::size_t, std::size_t> content_bounds(SphereCoding c, std::size_t n) {
  switch (c) {
    case SphereCoding::quant_zstd: return {6 * n, 6 * n};
    case SphereCoding::delta_zstd: return {3 * n, 9 * n};  // zigzag of |d| <= 64000: 1..3 bytes
    case SphereCoding::morton_zstd: return {n, 7 * n};     // 48-bit deltas: 1..7 bytes
    default: return {0, 0};
  }
}

bool known_coding(uint8_t c) { return c >= 1 && c <= 4; }

void put_u8_payload(std::vector<int16_t>& xyz, const Bytes& bytes) {
  const std::size_t shorts = (bytes.size() + 1) / 2;
  xyz.assign((shorts + 2) / 3 * 3, 0);
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    auto u = static_cast<uint16_t>(xyz[i / 2]);
    u = static_cast<uint16_t>(u | (static_cast<uint16_t>(bytes[i]) << (8 * (i % 2))));
    xyz[i / 2] = static_cast<int16_t>(u);
  }
}

Bytes payload_bytes(const std::vector<int16_t>& xyz) {
  Bytes b(xyz.size() * 2);
  for (std::size_t i = 0; i < xyz.size(); ++i) {
    const auto u = static_cast<uint16_t>(xyz[i]);
    b[2 * i] = static_cast<uint8_t>(u & 0xFF);
    b[2 * i + 1] = static_cast<uint8_t>(u >> 8);
  }
  return b;
}

std::vector<int16_t> encode_chunk(const std::vector<Q>& q, int step_units, const SubmapCoding& coding) {
  Bytes head{0, static_cast<uint8_t>(step_units)};
  put_varint(head, q.size());
  Bytes body = body_bitpack(q);
  head[0] = static_cast<uint8_t>(SphereCoding::bitpack);
  if (coding.coding != SphereCoding::bitpack) {
    Bytes z = body_coded(coding.coding, q, coding.zstd_level);
    if (!z.empty() && z.size() < body.size()) {
      body = std::move(z);
      head[0] = static_cast<uint8_t>(coding.coding);
    }
  }
  head.insert(head.end(), body.begin(), body.end());
  std::vector<int16_t> xyz;
  put_u8_payload(xyz, head);
  return xyz;
}

struct DCtxFree {
  void operator()(ZSTD_DCtx* c) const { ZSTD_freeDCtx(c); }
};

DecodedChunk fail(PayloadCheck c, double value, double limit) {
  DecodedChunk d;
  d.error = PayloadError{c, value, limit};
  return d;
}

}  // namespace

const char* to_string(SphereCoding c) {
  switch (c) {
    case SphereCoding::bitpack: return "bitpack";
    case SphereCoding::quant_zstd: return "quant_zstd";
    case SphereCoding::delta_zstd: return "delta_zstd";
    case SphereCoding::morton_zstd: return "morton_zstd";
  }
  return "unknown";
}

const char* to_string(PayloadCheck c) {
  switch (c) {
    case PayloadCheck::header: return "header";
    case PayloadCheck::step: return "step";
    case PayloadCheck::count: return "count";
    case PayloadCheck::bits: return "bits";
    case PayloadCheck::truncated: return "truncated";
    case PayloadCheck::frame: return "frame";
    case PayloadCheck::frame_size: return "frame_size";
    case PayloadCheck::body: return "body";
    case PayloadCheck::range: return "range";
    case PayloadCheck::padding: return "padding";
  }
  return "unknown";
}

float submap_scale(float radius) {
  if (!(radius > 32.0f)) return 0.001f;
  const double steps = std::ceil(static_cast<double>(radius) / 32.0);
  return static_cast<float>(0.001 * steps);
}

int coded_step_units(float radius, const SubmapCoding& coding) {
  const double scale = submap_scale(radius);
  if (!(coding.voxel_m > 0.0) || coding.steps_per_voxel <= 0) return kMinStepUnits;
  const double units = std::round(coding.voxel_m / coding.steps_per_voxel / scale);
  return static_cast<int>(std::clamp<double>(units, kMinStepUnits, kMaxStepUnits));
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
                                       uint32_t max_points, const SubmapCoding& coding) {
  max_points = std::clamp<uint32_t>(max_points, 1, kMaxChunkPoints);
  const float scale = submap_scale(radius);
  const double inv = 1.0 / static_cast<double>(scale);
  const double r2 = static_cast<double>(radius) * static_cast<double>(radius);

  // Offsets in scale units (kept in double until quantised once, to the raw unit or the step).
  std::vector<Eigen::Vector3d> offsets;
  offsets.reserve(cloud.size());
  for (const auto& p : cloud) {
    const Eigen::Vector3d d = p.cast<double>() - center;
    if (!(d.squaredNorm() <= r2)) continue;  // also drops NaN points
    const Eigen::Vector3d u = d * inv;
    if (u.cwiseAbs().maxCoeff() <= kMaxOffset + 0.5 - 1e-9) offsets.push_back(u);
  }
  const auto total = static_cast<uint32_t>(offsets.size());
  const uint32_t count = std::max<uint32_t>(1, (total + max_points - 1) / max_points);
  const bool coded = total >= kMinCodedPoints;
  const int step = coded ? coded_step_units(radius, coding) : 1;
  // Never beyond +-32000 scale units (a point at the sphere's edge may move by < one step).
  const int32_t lim = kMaxOffset / step;
  // A point that rounding would carry out of the sphere is rounded toward the centre instead
  // (still within one step): every decoded point lies within the radius asked for.
  const double r_units2 = r2 * inv * inv;
  std::vector<Q> units(offsets.size());
  for (std::size_t i = 0; i < offsets.size(); ++i) {
    const Eigen::Vector3d s = offsets[i] / step;
    Eigen::Vector3d q = s.array().round();
    if ((q * step).squaredNorm() > r_units2) q = s.unaryExpr([](double v) { return std::trunc(v); });
    for (int k = 0; k < 3; ++k) units[i][k] = std::clamp<int32_t>(static_cast<int32_t>(q[k]), -lim, lim);
  }
  // The codings that sort send the points in Morton order: neighbours differ by a few steps.
  if (coded && (coding.coding == SphereCoding::delta_zstd || coding.coding == SphereCoding::morton_zstd)) {
    std::vector<std::pair<uint64_t, uint32_t>> order(units.size());
    for (uint32_t i = 0; i < units.size(); ++i) order[i] = {morton(units[i]), i};
    std::sort(order.begin(), order.end());
    std::vector<Q> sorted(units.size());
    for (std::size_t i = 0; i < order.size(); ++i) sorted[i] = units[order[i].second];
    units.swap(sorted);
  }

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
    const std::size_t begin = std::size_t{i} * max_points;
    const std::size_t end = std::min(units.size(), begin + max_points);
    const std::vector<Q> part(units.begin() + static_cast<std::ptrdiff_t>(begin),
                              units.begin() + static_cast<std::ptrdiff_t>(end));
    if (coded) {
      c.xyz = encode_chunk(part, step, coding);
    } else {
      for (const auto& q : part)
        for (int32_t v : q) c.xyz.push_back(static_cast<int16_t>(v));
    }
    c.crc32 = chunk_crc32(c.xyz);
  }
  return chunks;
}

DecodedChunk decode_chunk_payload(const std::vector<int16_t>& payload, uint32_t total_points,
                                  uint32_t max_points) {
  DecodedChunk out;
  if (total_points < kMinCodedPoints) {
    if (payload.size() % 3 != 0 || payload.size() / 3 > max_points)
      return fail(PayloadCheck::count, static_cast<double>(payload.size()), 3.0 * max_points);
    for (int16_t v : payload)
      if (v < -kMaxOffset || v > kMaxOffset) return fail(PayloadCheck::range, v, kMaxOffset);
    out.xyz = payload;
    return out;
  }
  const Bytes b = payload_bytes(payload);
  const uint8_t* p = b.data();
  const uint8_t* const end = b.data() + b.size();
  if (b.size() < 3 || !known_coding(b[0])) return fail(PayloadCheck::header, b.empty() ? 0 : b[0], 4);
  const auto coding = static_cast<SphereCoding>(b[0]);
  const int step = b[1];
  if (step < kMinStepUnits) return fail(PayloadCheck::step, step, kMinStepUnits);
  p += 2;
  uint64_t n = 0;
  const uint64_t max_n = std::min<uint64_t>(kMaxChunkPoints, max_points);
  if (!get_varint(p, end, 3, n) || n == 0 || n > max_n)
    return fail(PayloadCheck::count, static_cast<double>(n), static_cast<double>(max_n));

  // Decoded straight into the offsets (3n int16: the one allocation n sets, at most 96 KiB).
  out.xyz.resize(3 * n);
  auto put = [&](std::size_t i, int k, int64_t v) {
    const int64_t u = v * step;
    if (std::abs(u) > kMaxOffset) return false;
    out.xyz[3 * i + k] = static_cast<int16_t>(u);
    return true;
  };
  if (coding == SphereCoding::bitpack) {
    if (p == end) return fail(PayloadCheck::truncated, 0, 1);
    const int bits = *p++;
    if (bits < 1 || bits > kMaxBits) return fail(PayloadCheck::bits, bits, kMaxBits);
    const std::size_t need = (3 * n * static_cast<std::size_t>(bits) + 7) / 8;
    if (need > static_cast<std::size_t>(end - p))
      return fail(PayloadCheck::truncated, static_cast<double>(need), static_cast<double>(end - p));
    uint64_t acc = 0;
    int have = 0;
    const uint32_t mask = (1u << bits) - 1;
    for (std::size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) {
        while (have < bits) {
          acc |= static_cast<uint64_t>(*p++) << have;
          have += 8;
        }
        const int32_t v = unzigzag(static_cast<uint32_t>(acc) & mask);
        if (!put(i, k, v)) return fail(PayloadCheck::range, v, kMaxOffset);
        acc >>= bits;
        have -= bits;
      }
    if (acc != 0) return fail(PayloadCheck::body, static_cast<double>(acc), 0);  // stray bits
  } else {
    const std::size_t avail = static_cast<std::size_t>(end - p);
    const std::size_t frame = ZSTD_findFrameCompressedSize(p, avail);
    if (ZSTD_isError(frame) || frame > avail) return fail(PayloadCheck::frame, static_cast<double>(avail), 0);
    const unsigned long long declared = ZSTD_getFrameContentSize(p, frame);
    if (declared == ZSTD_CONTENTSIZE_UNKNOWN || declared == ZSTD_CONTENTSIZE_ERROR)
      return fail(PayloadCheck::frame, static_cast<double>(frame), 0);
    const auto [lo, hi] = content_bounds(coding, n);
    if (declared < lo || declared > hi)
      return fail(PayloadCheck::frame_size, static_cast<double>(declared), static_cast<double>(hi));
    thread_local std::unique_ptr<ZSTD_DCtx, DCtxFree> dctx(ZSTD_createDCtx());
    if (!dctx) return fail(PayloadCheck::frame, 0, 0);
    Bytes raw(declared);
    const std::size_t got = ZSTD_decompressDCtx(dctx.get(), raw.data(), raw.size(), p, frame);
    if (ZSTD_isError(got) || got != declared) return fail(PayloadCheck::frame, static_cast<double>(declared), 0);
    p += frame;
    const uint8_t* r = raw.data();
    const uint8_t* const rend = raw.data() + raw.size();
    if (coding == SphereCoding::quant_zstd) {
      for (std::size_t i = 0; i < n; ++i)
        for (int k = 0; k < 3; ++k, r += 2) {
          const int16_t v = static_cast<int16_t>(static_cast<uint16_t>(r[0] | (r[1] << 8)));
          if (!put(i, k, v)) return fail(PayloadCheck::range, v, kMaxOffset);
        }
    } else if (coding == SphereCoding::delta_zstd) {
      int64_t prev[3] = {0, 0, 0};
      for (std::size_t i = 0; i < n; ++i)
        for (int k = 0; k < 3; ++k) {
          uint64_t u = 0;
          if (!get_varint(r, rend, 3, u)) return fail(PayloadCheck::body, static_cast<double>(i), static_cast<double>(n));
          prev[k] += unzigzag(static_cast<uint32_t>(u));
          if (!put(i, k, prev[k])) return fail(PayloadCheck::range, static_cast<double>(prev[k]), kMaxOffset);
        }
    } else {
      uint64_t m = 0;
      for (std::size_t i = 0; i < n; ++i) {
        uint64_t d = 0;
        if (!get_varint(r, rend, 7, d)) return fail(PayloadCheck::body, static_cast<double>(i), static_cast<double>(n));
        if (d >= kMortonLimit - m) return fail(PayloadCheck::range, static_cast<double>(m + d), static_cast<double>(kMortonLimit));
        m += d;
        const Q q = unmorton(m);
        for (int k = 0; k < 3; ++k)
          if (!put(i, k, q[k])) return fail(PayloadCheck::range, q[k], kMaxOffset);
      }
    }
    if (r != rend) return fail(PayloadCheck::body, static_cast<double>(rend - r), 0);
  }
  // Only the zero padding to a multiple of six bytes may follow.
  if (end - p >= 6) return fail(PayloadCheck::padding, static_cast<double>(end - p), 5);
  for (; p != end; ++p)
    if (*p != 0) return fail(PayloadCheck::padding, *p, 0);
  return out;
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
  o = align(o, 4) + 2 * 4;        // w_offset, w_step
  o = align(o, 4) + 4 + c.w_codes.size();
  o += 4;                         // encapsulation header
  return o + rtps_overhead(o);
}

std::size_t wire_bytes(const DescriptorBatch& b) {
  std::size_t o = 0;
  o = cdr_string(o, b.robot_id);
  o = align(o, 4) + 4;
  o = cdr_string(o, b.backend);
  o = align(o, 8) + 3 * 8;        // origin
  o = align(o, 4) + 4;            // keyframes.length
  for (const auto& k : b.keyframes) {
    o = align(o, 4) + 4;          // keyframe
    o += 3 * 4 + 4 * 4 + 2 * 4;   // position, rotation, q_offset, q_step
    o = align(o, 4) + 4 + k.q_codes.size();
  }
  o += 4;
  return o + rtps_overhead(o);
}

std::size_t submap_wire_bytes(const Cloud& points, const Eigen::Vector3d& center, float radius,
                              double voxel_m, const std::vector<float>& w) {
  SubmapRequest r;
  r.requester = "requester";  // ids of a typical length (robot_1 .. robot_12)
  r.responder = "responder";
  SubmapCoding coding;
  coding.voxel_m = voxel_m;
  std::vector<SubmapChunk> chunks = encode_submap(points, center, radius, r, kMaxChunkPoints, coding);
  if (!w.empty()) attach_w(chunks.front(), w);
  std::size_t bytes = 0;
  for (const auto& c : chunks) bytes += wire_bytes(c);
  return bytes;
}

std::size_t descriptor_wire_bytes(const std::vector<KeyframeDescriptor>& keyframes, std::size_t batch_size) {
  batch_size = std::max<std::size_t>(1, batch_size);
  std::size_t bytes = 0;
  for (std::size_t i = 0; i < keyframes.size(); i += batch_size) {
    const std::size_t end = std::min(keyframes.size(), i + batch_size);
    DescriptorBatch b = encode_descriptor_batch({keyframes.begin() + i, keyframes.begin() + end});
    b.robot_id = "robot_2";  // ids and backend name of a typical length
    b.backend = "fourier";
    bytes += wire_bytes(b);
  }
  return bytes;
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
  if (started() && (c.chunk_count != chunk_count_ || c.total_points != total_points_ ||
                    ctr != center_ || c.scale != scale_)) {
    ++rejected_;
    return Add::inconsistent;
  }
  if (started() && have_[c.chunk]) return Add::duplicate;
  const uint32_t lacking = started() ? total_points_ - points_received_ : c.total_points;
  // More points than the sphere still lacks is inconsistent (checked before decoding a raw
  // chunk, whose size says its count; a coded chunk's count is checked by the decoder).
  if (c.total_points < kMinCodedPoints && c.xyz.size() / 3 > lacking) { ++rejected_; return Add::inconsistent; }
  DecodedChunk d = decode_chunk_payload(c.xyz, c.total_points, kMaxChunkPoints);
  if (d.error) {
    last_payload_error_ = d.error;
    ++rejected_;
    return Add::bad_payload;
  }
  const auto n = static_cast<uint32_t>(d.xyz.size() / 3);
  if (n > lacking) { ++rejected_; return Add::inconsistent; }
  if (!started()) {
    requester_ = c.requester;
    responder_ = c.responder;
    chunk_count_ = c.chunk_count;
    total_points_ = c.total_points;
    center_ = ctr;
    scale_ = c.scale;
    chunks_.assign(chunk_count_, {});
    have_.assign(chunk_count_, false);
  }
  chunks_[c.chunk] = std::move(d.xyz);
  have_[c.chunk] = true;
  if (c.chunk == 0) w_ = packed_w_of(c);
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
