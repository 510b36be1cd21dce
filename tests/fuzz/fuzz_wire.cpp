// libFuzzer target: every wire message type built from the fuzzer's bytes goes through
// validate() (transport/validate.hpp), sequences of chunks through SubmapReassembler, and
// encode_submap's replies to a valid request back through the reassembler. Crashes,
// sanitizer reports (ASan, UBSan) and large allocations (-malloc_limit_mb) are findings;
// so is a broken invariant (__builtin_trap below):
//  - an accepted reassembly never holds more chunks than max_sphere_chunks() nor more
//    points than its total, which is within max_sphere_points;
//  - every reply encode_submap makes for a request that validate() accepts, in every
//    coding and quantisation step, is accepted and reassembled completely (an honest
//    responder is never refused), to as many points as it sent, all within the radius;
//  - a coded payload (decode_chunk_payload: header, bitpack body or a zstd frame whose
//    content the fuzzer writes) decodes to exactly 3n offsets within +-32000 units, or is
//    refused with a named check; it never allocates beyond what n points take.
// Sources: tests/fuzz/fuzz_wire.cpp, transport/validate.cpp, transport/submap_codec.cpp.
//   clang++ -std=c++17 -O1 -g -fsanitize=fuzzer,address,undefined -I. -I/usr/include/eigen3 \
//     tests/fuzz/fuzz_wire.cpp transport/validate.cpp transport/submap_codec.cpp -lzstd -o fuzz_wire
//   ./fuzz_wire -max_total_time=60 -malloc_limit_mb=256
#include <fuzzer/FuzzedDataProvider.h>
#include <zstd.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "core/common/pose_check.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/submap_codec.hpp"
#include "transport/validate.hpp"

using namespace frame::transport;

namespace {

// Bounds on what one input builds: the fuzzer explores values, not gigabytes. The message
// sizes that matter (q of 257 floats, 16385-point chunks) are within them.
constexpr std::size_t kMaxKeyframes = 24;
constexpr std::size_t kMaxFloats = 1100;
constexpr std::size_t kMaxChunks = 72;
constexpr std::size_t kMaxCloud = 2000;

void check(bool ok) {
  if (!ok) __builtin_trap();
}

// Doubles with every bit pattern reachable (NaN, Inf, denormals), or small "sane" values.
double any_double(FuzzedDataProvider& in) {
  switch (in.ConsumeIntegralInRange<int>(0, 3)) {
    case 0: {
      const uint64_t bits = in.ConsumeIntegral<uint64_t>();
      double d;
      std::memcpy(&d, &bits, sizeof d);
      return d;
    }
    case 1: return in.ConsumeFloatingPointInRange<double>(-1e3, 1e3);
    case 2: return static_cast<double>(in.ConsumeIntegralInRange<int>(-2, 2));
    default: return in.ConsumeFloatingPoint<double>();
  }
}
float any_float(FuzzedDataProvider& in) {
  if (in.ConsumeBool()) {
    const uint32_t bits = in.ConsumeIntegral<uint32_t>();
    float f;
    std::memcpy(&f, &bits, sizeof f);
    return f;
  }
  return in.ConsumeFloatingPointInRange<float>(-600.f, 600.f);
}

std::string any_string(FuzzedDataProvider& in) {
  switch (in.ConsumeIntegralInRange<int>(0, 2)) {
    case 0: return "robot-" + std::to_string(in.ConsumeIntegralInRange<int>(0, 3));
    case 1: return in.ConsumeRandomLengthString(80);
    default: return std::string(in.ConsumeIntegralInRange<std::size_t>(0, 70), 'r');
  }
}

Pose12 any_pose(FuzzedDataProvider& in) {
  Pose12 p{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};
  if (in.ConsumeBool()) {
    const double yaw = in.ConsumeFloatingPointInRange<double>(-4, 4), c = std::cos(yaw), s = std::sin(yaw);
    p = {c, -s, 0, any_double(in), s, c, 0, any_double(in), 0, 0, 1, any_double(in)};
  } else {
    for (auto& x : p) x = any_double(in);
  }
  return p;
}

std::vector<float> any_floats(FuzzedDataProvider& in) {
  std::vector<float> v(in.ConsumeIntegralInRange<std::size_t>(0, kMaxFloats));
  for (auto& x : v) {
    if (in.remaining_bytes() == 0) break;
    x = any_float(in);
  }
  return v;
}

// Packed q/w codes: a byte each, up to a few past the 256 allowed.
std::vector<uint8_t> any_codes(FuzzedDataProvider& in) {
  std::vector<uint8_t> v(in.ConsumeIntegralInRange<std::size_t>(0, 260));
  for (auto& x : v) {
    if (in.remaining_bytes() == 0) break;
    x = in.ConsumeIntegral<uint8_t>();
  }
  return v;
}

// A unit quaternion (rotation about z) or any four floats.
std::array<float, 4> any_rotation(FuzzedDataProvider& in) {
  if (in.ConsumeBool()) {
    const float h = in.ConsumeFloatingPointInRange<float>(-3.2f, 3.2f);
    return {0.0f, 0.0f, std::sin(h), std::cos(h)};
  }
  return {any_float(in), any_float(in), any_float(in), any_float(in)};
}

// A rejection must name a real check and describe itself.
void exercise(const std::optional<WireRejection>& r) {
  if (!r) return;
  check(std::string(to_string(r->check)) != "unknown");
  check(!describe(*r).empty());
}

SubmapChunk any_chunk(FuzzedDataProvider& in, const SubmapRequest& req) {
  SubmapChunk c;
  const bool plausible = in.ConsumeBool();
  c.requester = plausible ? req.requester : any_string(in);
  c.responder = plausible ? req.responder : any_string(in);
  c.request_id = plausible ? req.request_id : in.ConsumeIntegral<uint32_t>();
  c.chunk = in.ConsumeBool() ? in.ConsumeIntegralInRange<uint32_t>(0, 70) : in.ConsumeIntegral<uint32_t>();
  c.chunk_count = in.ConsumeBool() ? in.ConsumeIntegralInRange<uint32_t>(0, 70) : in.ConsumeIntegral<uint32_t>();
  c.total_points = in.ConsumeBool() ? in.ConsumeIntegralInRange<uint32_t>(0, 1u << 21) : in.ConsumeIntegral<uint32_t>();
  for (auto& x : c.center) x = plausible ? in.ConsumeFloatingPointInRange<double>(-100, 100) : any_double(in);
  c.scale = plausible ? 0.001f * static_cast<float>(in.ConsumeIntegralInRange<int>(1, 20)) : any_float(in);
  // xyz from the input's own bytes (a wire sequence is bounded by its payload), or a
  // large run of one value to reach the per-chunk point bound.
  if (in.ConsumeIntegralInRange<int>(0, 15) == 0) {
    c.xyz.assign(3 * in.ConsumeIntegralInRange<std::size_t>(16380, 16390) + in.ConsumeIntegralInRange<int>(0, 2),
                 static_cast<int16_t>(in.ConsumeIntegral<uint16_t>()));
  } else {
    const std::size_t n = in.ConsumeIntegralInRange<std::size_t>(0, 3 * 64 + 2);
    for (std::size_t i = 0; i < n && in.remaining_bytes() >= 2; ++i)
      c.xyz.push_back(static_cast<int16_t>(in.ConsumeIntegral<uint16_t>()));
  }
  c.crc32 = in.ConsumeBool() ? chunk_crc32(c.xyz) : in.ConsumeIntegral<uint32_t>();
  c.w_offset = in.ConsumeBool() ? 0.0f : any_float(in);
  c.w_step = in.ConsumeBool() ? 0.004f : any_float(in);
  c.w_codes = any_codes(in);
  return c;
}

void reassemble(FuzzedDataProvider& in, const WireLimits& limits) {
  SubmapRequest req;
  req.requester = "robot-a";
  req.responder = "robot-b";
  req.request_id = in.ConsumeIntegral<uint32_t>();
  SubmapReassembler re(req.request_id, limits);
  const std::size_t n = in.ConsumeIntegralInRange<std::size_t>(1, kMaxChunks);
  for (std::size_t i = 0; i < n && in.remaining_bytes() > 0; ++i) {
    const SubmapChunk c = any_chunk(in, req);
    const auto before = re.chunks_received();
    const auto r = re.add(c);
    if (r == SubmapReassembler::Add::invalid) {
      check(re.last_rejection().has_value());
      check(validate(c, limits).has_value());
      exercise(re.last_rejection());
    }
    if (r == SubmapReassembler::Add::bad_payload) {
      check(re.last_payload_error().has_value());
      check(std::string(to_string(re.last_payload_error()->check)) != "unknown");
    }
    if (r == SubmapReassembler::Add::accepted) {
      check(!validate(c, limits));
      // An accepted chunk 0's w decodes (its header was checked), to finite values.
      if (c.chunk == 0 && !re.w().codes.empty()) {
        const auto w = unpack_w(re.w());
        check(!w.error);
        for (float x : w.values) check(std::isfinite(x));
      }
      check(re.chunks_received() == before + 1);
    } else {
      check(re.chunks_received() == before);
    }
    if (re.started()) {
      check(re.chunk_count() <= max_sphere_chunks(limits));
      check(re.total_points() <= limits.max_sphere_points);
      check(re.points_received() <= re.total_points());
      check(re.missing_chunks().size() == re.chunk_count() - re.chunks_received());
    }
  }
  if (re.started()) check(re.points().size() == re.points_received());
  if (re.complete()) check(re.missing_chunks().empty());
}

// An honest responder: whatever it encodes for a valid request must be taken.
void round_trip(FuzzedDataProvider& in, const WireLimits& limits) {
  SubmapRequest req;
  req.requester = "robot-a";
  req.responder = "robot-b";
  req.request_id = in.ConsumeIntegral<uint32_t>();
  req.keyframe = in.ConsumeIntegralInRange<int32_t>(0, 1000);
  req.radius = in.ConsumeBool() ? in.ConsumeFloatingPointInRange<float>(0.f, 520.f) : any_float(in);
  if (validate(req, limits)) return;  // the daemon never serves an invalid request
  // The centre is a validated keyframe position (|t| <= 1e6 m).
  const Eigen::Vector3d center(in.ConsumeFloatingPointInRange<double>(-1e6, 1e6),
                               in.ConsumeFloatingPointInRange<double>(-1e6, 1e6),
                               in.ConsumeFloatingPointInRange<double>(-1e6, 1e6));
  frame::Cloud cloud(in.ConsumeIntegralInRange<std::size_t>(0, kMaxCloud));
  for (auto& p : cloud) {
    if (in.ConsumeBool()) {
      const double r = req.radius;
      p = (center + Eigen::Vector3d(in.ConsumeFloatingPointInRange<double>(-r, r),
                                    in.ConsumeFloatingPointInRange<double>(-r, r),
                                    in.ConsumeFloatingPointInRange<double>(-r, r)))
              .cast<float>();
    } else {
      p = Eigen::Vector3f(any_float(in), any_float(in), any_float(in));
    }
  }
  const uint32_t max_points = in.ConsumeBool() ? kMaxChunkPoints : in.ConsumeIntegralInRange<uint32_t>(1, kMaxChunkPoints);
  SubmapCoding coding;
  coding.coding = static_cast<SphereCoding>(in.ConsumeIntegralInRange<int>(1, 4));
  coding.voxel_m = in.ConsumeBool() ? 0.0 : in.ConsumeFloatingPointInRange<double>(0.0, 2.0);
  coding.steps_per_voxel = in.ConsumeIntegralInRange<int>(0, 32);
  const auto chunks = encode_submap(cloud, center, req.radius, req, max_points, coding);
  // More chunks than the largest sphere takes: only with a chunk size below the default.
  if (chunks.size() > max_sphere_chunks(limits)) {
    check(max_points < kMaxChunkPoints);
    return;
  }
  SubmapReassembler re(req.request_id, limits);
  for (const auto& c : chunks) {
    const auto v = validate(c, limits);
    exercise(v);
    check(!v);
    check(re.add(c) == SubmapReassembler::Add::accepted);
  }
  check(re.complete());
  const frame::Cloud back = re.points();
  check(back.size() == chunks.front().total_points);
  // Within the radius, up to float rounding of map-frame coordinates (|centre| <= 1e6 m).
  const double slack = 1e-6 * center.cwiseAbs().maxCoeff() * 4 + 1e-4;
  for (const auto& p : back) check((p.cast<double>() - center).norm() <= req.radius + slack);
}

// A coded payload from the fuzzer's bytes: a header it chooses, then either raw bytes or a
// zstd frame of raw bytes (so that the decoder's frame checks and varint parsing both see
// fuzzer-controlled input).
void decode_payload(FuzzedDataProvider& in) {
  std::vector<uint8_t> b;
  b.push_back(in.ConsumeIntegralInRange<uint8_t>(0, 5));  // coding, one beyond each end
  b.push_back(in.ConsumeIntegral<uint8_t>());             // step
  uint32_t n = in.ConsumeBool() ? in.ConsumeIntegralInRange<uint32_t>(0, 64) : in.ConsumeIntegral<uint32_t>() % (kMaxChunkPoints + 2);
  while (n >= 0x80) b.push_back(static_cast<uint8_t>(n | 0x80)), n >>= 7;
  b.push_back(static_cast<uint8_t>(n));
  const bool framed = in.ConsumeBool();
  const std::vector<uint8_t> body = in.ConsumeBytes<uint8_t>(in.ConsumeIntegralInRange<std::size_t>(0, 4096));
  if (framed) {
    std::vector<uint8_t> z(ZSTD_compressBound(body.size()));
    const std::size_t zn = ZSTD_compress(z.data(), z.size(), body.data(), body.size(), 1);
    if (ZSTD_isError(zn)) return;
    b.insert(b.end(), z.begin(), z.begin() + static_cast<std::ptrdiff_t>(zn));
  } else {
    b.insert(b.end(), body.begin(), body.end());
  }
  b.resize(b.size() + in.ConsumeIntegralInRange<std::size_t>(0, 7), in.ConsumeBool() ? 0 : 1);
  std::vector<int16_t> xyz((b.size() + 1) / 2);
  for (std::size_t i = 0; i < b.size(); ++i)
    xyz[i / 2] = static_cast<int16_t>(static_cast<uint16_t>(xyz[i / 2]) | (b[i] << (8 * (i % 2))));
  const uint32_t total = in.ConsumeBool() ? 1000 : in.ConsumeIntegralInRange<uint32_t>(0, 1u << 20);
  const DecodedChunk d = decode_chunk_payload(xyz, total, kMaxChunkPoints);
  if (d.error) {
    check(std::string(to_string(d.error->check)) != "unknown");
    check(d.xyz.empty());
    return;
  }
  check(d.xyz.size() % 3 == 0 && d.xyz.size() / 3 <= kMaxChunkPoints);
  for (int16_t v : d.xyz) check(v >= -32000 && v <= 32000);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  FuzzedDataProvider in(data, size);
  const WireLimits limits;
  switch (in.ConsumeIntegralInRange<int>(0, 8)) {
    case 0: {
      DescriptorBatch m;
      m.robot_id = any_string(in);
      m.batch = in.ConsumeIntegral<uint32_t>();
      m.backend = in.ConsumeBool() ? std::string("fourier") : any_string(in);
      m.keyframes.resize(in.ConsumeIntegralInRange<std::size_t>(0, kMaxKeyframes));
      for (auto& k : m.keyframes) {
        k.keyframe = in.ConsumeIntegral<int32_t>();
        for (auto& x : k.position) x = in.ConsumeBool() ? in.ConsumeFloatingPointInRange<float>(-1e3f, 1e3f) : any_float(in);
        k.rotation = any_rotation(in);
        k.q_offset = in.ConsumeBool() ? 0.0f : any_float(in);
        k.q_step = in.ConsumeBool() ? 0.015f : any_float(in);
        k.q_codes = any_codes(in);
      }
      for (auto& x : m.origin) x = in.ConsumeBool() ? 0.0 : any_double(in);
      const auto r = validate(m, limits);
      exercise(r);
      // What validation accepts decodes to a rigid pose within range and finite q.
      if (!r)
        for (const auto& k : m.keyframes) {
          const frame::KeyframeDescriptor d = decode_keyframe(m, k);
          check(!frame::pose_problem(d.T_map_sensor));
          check(d.d.q.size() == k.q_codes.size());
          for (float x : d.d.q) check(std::isfinite(x));
        }
      break;
    }
    case 1: {
      Status m;
      m.robot_id = any_string(in);
      m.version = any_string(in);
      m.descriptor_backend = any_string(in);
      m.keyframes = in.ConsumeIntegral<uint32_t>();
      m.map_points = in.ConsumeIntegral<uint64_t>();
      m.instance = in.ConsumeIntegral<uint64_t>();
      m.stamp = any_double(in);
      exercise(validate(m, limits));
      break;
    }
    case 2: {
      SubmapRequest m;
      m.requester = any_string(in);
      m.responder = any_string(in);
      m.request_id = in.ConsumeIntegral<uint32_t>();
      m.keyframe = in.ConsumeIntegral<int32_t>();
      m.radius = any_float(in);
      exercise(validate(m, limits));
      break;
    }
    case 3: {
      SubmapRequest req;
      req.requester = "robot-a";
      req.responder = "robot-b";
      exercise(validate(any_chunk(in, req), limits));
      break;
    }
    case 4: {
      MergeResultMsg m;
      m.robot_id = any_string(in);
      m.peer_id = any_string(in);
      const int s = in.ConsumeIntegralInRange<int>(0, 3);
      m.status = s == 0 ? "merged" : s == 1 ? "no_overlap" : s == 2 ? "composed" : any_string(in);
      m.T_own_peer = any_pose(in);
      m.own_keyframe = in.ConsumeIntegral<int32_t>();
      m.peer_keyframe = in.ConsumeIntegral<int32_t>();
      m.fitness = any_double(in);
      m.rmse_m = any_double(in);
      m.inlier_ratio = any_double(in);
      m.min_eigenvalue = any_double(in);
      m.stamp = any_double(in);
      m.via = in.ConsumeRandomLengthString(1200);
      exercise(validate(m, limits));
      break;
    }
    case 5: {
      KeyframeMsg m;
      m.robot_id = any_string(in);
      m.keyframe = in.ConsumeIntegral<int32_t>();
      m.pose = any_pose(in);
      m.stamp = any_double(in);
      m.xyz = any_floats(in);
      exercise(validate(m, limits));
      break;
    }
    case 6: reassemble(in, limits); break;
    case 7: decode_payload(in); break;
    default: round_trip(in, limits); break;
  }
  return 0;
}
