// Submap codec: round trip of every coding, the size bound, corrupt/inconsistent chunks,
// duplicates and missing chunks, and the decoder against hostile payloads (sizes, counts,
// zstd frames that lie about their content size, bombs).
#include <gtest/gtest.h>

#include <zstd.h>

#include <algorithm>
#include <random>

#include "transport/submap_codec.hpp"

using namespace frame::transport;

namespace {

frame::Cloud random_ball(int n, const Eigen::Vector3d& c, float r, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-r, r);
  frame::Cloud out;
  while (static_cast<int>(out.size()) < n) {
    Eigen::Vector3f d(u(rng), u(rng), u(rng));
    if (d.norm() <= r) out.push_back(c.cast<float>() + d);
  }
  return out;
}

SubmapRequest req(uint32_t id) {
  SubmapRequest r;
  r.requester = "a";
  r.responder = "b";
  r.request_id = id;
  r.radius = 20.f;
  return r;
}

TEST(TransportCodec, ScaleFromRadius) {
  EXPECT_FLOAT_EQ(submap_scale(10.f), 0.001f);
  EXPECT_FLOAT_EQ(submap_scale(32.f), 0.001f);
  EXPECT_FLOAT_EQ(submap_scale(33.f), 0.002f);
  EXPECT_FLOAT_EQ(submap_scale(100.f), 0.004f);
}

TEST(TransportCodec, Crc32MatchesZlib) {
  // crc32 of the bytes "12" "34" as two little-endian int16: 0x3231, 0x3433 -> "1234".
  std::vector<int16_t> v{0x3231, 0x3433};
  EXPECT_EQ(chunk_crc32(v), 0x9BE3E0A3u);  // zlib.crc32(b"1234")
  EXPECT_EQ(chunk_crc32({}), 0u);
}

// Decoded points as integer scale units, sorted: codings that reorder compare as sets.
std::vector<std::array<long, 3>> sorted_units(const frame::Cloud& pts, const Eigen::Vector3d& c, double scale) {
  std::vector<std::array<long, 3>> out;
  for (const auto& p : pts) {
    const Eigen::Vector3d d = (p.cast<double>() - c) / scale;
    out.push_back({std::lround(d.x()), std::lround(d.y()), std::lround(d.z())});
  }
  std::sort(out.begin(), out.end());
  return out;
}

frame::Cloud round_trip(const std::vector<SubmapChunk>& chunks, uint32_t id) {
  SubmapReassembler re(id);
  for (const auto& c : chunks) EXPECT_EQ(re.add(c), SubmapReassembler::Add::accepted);
  EXPECT_TRUE(re.complete());
  return re.points();
}

constexpr SphereCoding kCodings[] = {SphereCoding::bitpack, SphereCoding::quant_zstd, SphereCoding::delta_zstd,
                                     SphereCoding::morton_zstd};

}  // namespace

TEST(TransportCodec, RoundTripWithinHalfAStep) {
  for (float radius : {10.f, 32.f, 50.f, 120.f}) {
    const Eigen::Vector3d center(1234.5, -678.25, 12.0);
    auto cloud = random_ball(40000, center, radius, 7);
    // Points outside the sphere are dropped.
    cloud.push_back(center.cast<float>() + Eigen::Vector3f(radius * 1.5f, 0, 0));
    const double scale = submap_scale(radius);
    for (double voxel : {0.0, 0.1, 0.25, 0.5}) {
      SubmapCoding coding;
      coding.voxel_m = voxel;
      coding.coding = SphereCoding::bitpack;  // keeps the order: compared point by point
      const double step = scale * coded_step_units(radius, coding);
      EXPECT_LE(step, std::max(2 * scale, voxel / kStepsPerVoxel + scale / 2)) << radius << " " << voxel;
      const auto chunks = encode_submap(cloud, center, radius, req(3), 16384, coding);
      ASSERT_EQ(chunks.size(), 3u);
      for (const auto& c : chunks) {
        EXPECT_LE(c.xyz.size(), 3u * 16384u);
        EXPECT_EQ(c.total_points, 40000u);
      }
      const auto back = round_trip(chunks, 3);
      ASSERT_EQ(back.size(), 40000u);
      double worst = 0;
      for (std::size_t i = 0; i < back.size(); ++i)
        worst = std::max(worst, static_cast<double>((back[i] - cloud[i]).cwiseAbs().maxCoeff()));
      // Half a step (within 32000 units: one step at the very edge) plus float rounding of
      // map-frame coordinates near 1000 m.
      EXPECT_LE(worst, step + 2e-4) << "radius " << radius << " voxel " << voxel;
      // Rounding never carries a point out of the sphere.
      double farthest = 0;
      for (const auto& p : back) farthest = std::max(farthest, (p.cast<double>() - center).norm());
      EXPECT_LE(farthest, radius + 2e-4) << "radius " << radius << " voxel " << voxel;
      // Every other coding decodes to the same points (as a set: the sorting ones reorder).
      const auto expected = sorted_units(back, center, scale);
      for (SphereCoding k : kCodings) {
        coding.coding = k;
        const auto other = round_trip(encode_submap(cloud, center, radius, req(3), 16384, coding), 3);
        EXPECT_EQ(sorted_units(other, center, scale), expected) << to_string(k) << " radius " << radius;
      }
    }
  }
}

// A coded chunk is never larger than the raw one (validate(SubmapChunk) allows 6 B a point),
// whatever the points: for random ones the encoder falls back to bitpack.
TEST(TransportCodec, CodedNeverLargerThanRaw) {
  for (uint32_t n : {kMinCodedPoints, kMinCodedPoints + 1, 100u, 5000u}) {
    const auto cloud = random_ball(static_cast<int>(n), Eigen::Vector3d::Zero(), 30.f, n);
    for (SphereCoding k : kCodings)
      for (uint32_t max_points : {n, std::max(1u, n / 50)}) {  // at most 50 chunks (validate allows 64)
        SubmapCoding coding;
        coding.coding = k;
        const auto chunks = encode_submap(cloud, Eigen::Vector3d::Zero(), 30.f, req(1), max_points, coding);
        for (const auto& c : chunks) {
          EXPECT_EQ(c.xyz.size() % 3, 0u);
          EXPECT_LE(c.xyz.size(), 3u * n) << to_string(k) << " n " << n << " max " << max_points;
          const auto v = validate(c);
          EXPECT_FALSE(v) << to_string(k) << " n " << n << " max " << max_points << ": " << (v ? describe(*v) : "");
        }
        EXPECT_EQ(round_trip(chunks, 1).size(), n);
      }
  }
}

// A sphere as the daemon sends it (0.25 m voxels, morton_zstd): a few bytes a point.
TEST(TransportCodec, VoxelisedSphereCompresses) {
  frame::Cloud cloud;  // a 0.25 m grid on the walls and floor of a 6 m wide tunnel, 40 m long
  for (float x = -20.f; x < 20.f; x += 0.25f)
    for (float s = -3.f; s <= 3.f; s += 0.25f) {
      cloud.emplace_back(x, s, -1.5f);
      cloud.emplace_back(x, -3.f, s * 0.5f);
      cloud.emplace_back(x, 3.f, s * 0.5f);
    }
  SubmapCoding coding;
  coding.voxel_m = 0.25;
  const std::size_t raw = cloud.size() * 6;  // int16 x y z, before coding
  std::size_t coded = 0;
  SubmapRequest named = req(1);  // the ids submap_wire_bytes counts with
  named.requester = "requester", named.responder = "responder";
  for (const auto& c : encode_submap(cloud, Eigen::Vector3d::Zero(), 25.f, named, kMaxChunkPoints, coding)) coded += wire_bytes(c);
  std::printf("[ figures ] tunnel grid %zu points: raw xyz %zu B, coded %zu B on the wire (%.2f B a point)\n", cloud.size(), raw,
              coded, static_cast<double>(coded) / cloud.size());
  EXPECT_LT(coded * 4, raw);
  EXPECT_EQ(coded, submap_wire_bytes(cloud, Eigen::Vector3d::Zero(), 25.f, 0.25));
}

TEST(TransportCodec, SizeBoundRespected) {
  const auto cloud = random_ball(100000, Eigen::Vector3d::Zero(), 30.f, 1);
  const auto chunks = encode_submap(cloud, Eigen::Vector3d::Zero(), 30.f, req(1), 100000);
  ASSERT_EQ(chunks.size(), 7u);  // clamped to kMaxChunkPoints
  for (const auto& c : chunks) {
    EXPECT_LE(c.xyz.size() / 3, kMaxChunkPoints);
    EXPECT_EQ(c.chunk_count, 7u);
    EXPECT_LT(wire_bytes(c), 110000u);
    EXPECT_GT(wire_bytes(c), c.xyz.size() * 2);
  }
  EXPECT_EQ(round_trip(chunks, 1).size(), 100000u);
  const auto small = encode_submap(cloud, Eigen::Vector3d::Zero(), 30.f, req(1), 1000);
  EXPECT_EQ(small.size(), 100u);
}

TEST(TransportCodec, EmptySphereIsOneEmptyChunk) {
  const frame::Cloud cloud{{100.f, 100.f, 100.f}};
  const auto chunks = encode_submap(cloud, Eigen::Vector3d::Zero(), 10.f, req(2));
  ASSERT_EQ(chunks.size(), 1u);
  EXPECT_TRUE(chunks[0].xyz.empty());
  SubmapReassembler re(2);
  EXPECT_EQ(re.add(chunks[0]), SubmapReassembler::Add::accepted);
  EXPECT_TRUE(re.complete());
  EXPECT_TRUE(re.points().empty());
}

TEST(TransportCodec, CorruptChunkRejected) {
  const auto cloud = random_ball(5000, Eigen::Vector3d::Zero(), 10.f, 2);
  auto chunks = encode_submap(cloud, Eigen::Vector3d::Zero(), 10.f, req(4), 2000);
  ASSERT_EQ(chunks.size(), 3u);
  SubmapReassembler re(4);
  auto bad = chunks[1];
  bad.xyz[10] ^= 0x40;
  EXPECT_EQ(re.add(bad), SubmapReassembler::Add::bad_crc);
  EXPECT_EQ(re.add(chunks[0]), SubmapReassembler::Add::accepted);
  EXPECT_EQ(re.add(chunks[2]), SubmapReassembler::Add::accepted);
  EXPECT_FALSE(re.complete());
  EXPECT_EQ(re.missing_chunks(), std::vector<uint32_t>{1});
  EXPECT_EQ(re.add(chunks[1]), SubmapReassembler::Add::accepted);
  EXPECT_TRUE(re.complete());
  EXPECT_EQ(re.rejected(), 1u);
}

TEST(TransportCodec, InconsistentChunksRejected) {
  const auto cloud = random_ball(5000, Eigen::Vector3d::Zero(), 10.f, 3);
  auto chunks = encode_submap(cloud, Eigen::Vector3d::Zero(), 10.f, req(5), 2000);
  SubmapReassembler re(5);
  ASSERT_EQ(re.add(chunks[0]), SubmapReassembler::Add::accepted);
  auto c = chunks[1];
  c.chunk_count = 4;
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::inconsistent);
  c = chunks[1];
  c.total_points = 4999;
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::inconsistent);
  c = chunks[1];
  c.center[0] += 1;
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::inconsistent);
  // Malformed on its own (validate()): rejected before the reassembly looks at it.
  c = chunks[1];
  c.chunk = 7;
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::invalid);
  ASSERT_TRUE(re.last_rejection());
  EXPECT_EQ(re.last_rejection()->check, WireCheck::chunk_index);
  c = chunks[1];
  c.xyz.pop_back();
  c.crc32 = chunk_crc32(c.xyz);
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::invalid);
  EXPECT_EQ(re.last_rejection()->check, WireCheck::chunk_points);
  c = chunks[1];
  c.request_id = 6;
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::other_request);
  c = chunks[1];
  c.requester = "someone-else";
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::other_request);
  // A coded chunk with bytes after its body (a second chunk's payload appended): refused.
  c = chunks[1];
  c.xyz.insert(c.xyz.end(), chunks[2].xyz.begin(), chunks[2].xyz.end());
  c.crc32 = chunk_crc32(c.xyz);
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::bad_payload);
  ASSERT_TRUE(re.last_payload_error());
  EXPECT_EQ(re.last_payload_error()->check, PayloadCheck::padding);
  // A coded chunk of more points than the other chunks leave: inconsistent.
  SubmapRequest r5 = req(5);
  const auto big = encode_submap(random_ball(5000, Eigen::Vector3d::Zero(), 10.f, 3), Eigen::Vector3d::Zero(), 10.f, r5, 4000);
  c = big[0];  // 4000 points, where chunks 1 and 2 (2000 + 1000) are lacking
  c.chunk = 1;
  c.chunk_count = 3;
  c.crc32 = chunk_crc32(c.xyz);
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::inconsistent);
  EXPECT_EQ(re.chunks_received(), 1u);
}

// Spheres below kMinCodedPoints are raw: the old checks on their point counts hold.
TEST(TransportCodec, RawSphereCountsChecked) {
  const auto cloud = random_ball(static_cast<int>(kMinCodedPoints) - 1, Eigen::Vector3d::Zero(), 10.f, 3);
  auto chunks = encode_submap(cloud, Eigen::Vector3d::Zero(), 10.f, req(5), 5);
  ASSERT_EQ(chunks.size(), 3u);
  EXPECT_EQ(chunks[0].xyz.size(), 15u);  // 5 points, 3 int16 each
  SubmapReassembler re(5);
  ASSERT_EQ(re.add(chunks[0]), SubmapReassembler::Add::accepted);
  // A chunk claiming more points than the total allows: invalid on its own...
  auto c = chunks[1];
  for (int i = 0; i < 3; ++i) c.xyz.insert(c.xyz.end(), chunks[0].xyz.begin(), chunks[0].xyz.end());
  c.crc32 = chunk_crc32(c.xyz);
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::invalid);
  EXPECT_EQ(re.last_rejection()->check, WireCheck::chunk_points);
  // ...and, within the total but beyond what the other chunks leave, inconsistent.
  c = chunks[1];
  c.xyz.insert(c.xyz.end(), chunks[0].xyz.begin(), chunks[0].xyz.end());
  c.xyz.insert(c.xyz.end(), chunks[0].xyz.begin(), chunks[0].xyz.end());
  c.crc32 = chunk_crc32(c.xyz);
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::inconsistent);
  // An offset beyond the +-32000 units any encoder sends: refused, not decoded.
  c = chunks[1];
  c.xyz[4] = -32768;
  c.crc32 = chunk_crc32(c.xyz);
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::bad_payload);
  EXPECT_EQ(re.last_payload_error()->check, PayloadCheck::range);
  EXPECT_EQ(re.add(chunks[1]), SubmapReassembler::Add::accepted);
  EXPECT_EQ(re.add(chunks[2]), SubmapReassembler::Add::accepted);
  ASSERT_TRUE(re.complete());
  const auto back = re.points();
  ASSERT_EQ(back.size(), cloud.size());
  for (std::size_t i = 0; i < back.size(); ++i) EXPECT_LE((back[i] - cloud[i]).cwiseAbs().maxCoeff(), 0.0005f + 1e-6f);
}

TEST(TransportCodec, DuplicatesIgnoredMissingReported) {
  const auto cloud = random_ball(10000, Eigen::Vector3d(5, 5, 5), 15.f, 4);
  auto chunks = encode_submap(cloud, Eigen::Vector3d(5, 5, 5), 15.f, req(9), 1500);
  ASSERT_EQ(chunks.size(), 7u);
  SubmapReassembler re(9);
  EXPECT_FALSE(re.started());
  // Out of order with duplicates, chunk 3 missing.
  for (uint32_t i : {6u, 0u, 2u, 2u, 1u, 6u, 5u, 4u, 0u}) re.add(chunks[i]);
  EXPECT_TRUE(re.started());
  EXPECT_FALSE(re.complete());
  EXPECT_EQ(re.chunks_received(), 6u);
  EXPECT_EQ(re.missing_chunks(), std::vector<uint32_t>{3});
  EXPECT_EQ(re.add(chunks[1]), SubmapReassembler::Add::duplicate);
  EXPECT_EQ(re.add(chunks[3]), SubmapReassembler::Add::accepted);
  ASSERT_TRUE(re.complete());
  EXPECT_EQ(re.points().size(), 10000u);
  EXPECT_EQ(re.points_received(), 10000u);
  // Points come back in chunk order whatever the arrival order.
  const auto in_order = round_trip(chunks, 9);
  ASSERT_EQ(in_order.size(), 10000u);
  EXPECT_EQ(re.points().front(), in_order.front());
  EXPECT_EQ(re.points().back(), in_order.back());
  EXPECT_EQ(sorted_units(re.points(), Eigen::Vector3d(5, 5, 5), 0.001), sorted_units(in_order, Eigen::Vector3d(5, 5, 5), 0.001));
}

// ---- the decoder against hostile payloads ------------------------------------------------

namespace {

std::vector<int16_t> as_payload(const std::vector<uint8_t>& b) {
  std::vector<int16_t> xyz(((b.size() + 1) / 2 + 2) / 3 * 3, 0);
  for (std::size_t i = 0; i < b.size(); ++i)
    xyz[i / 2] = static_cast<int16_t>(static_cast<uint16_t>(xyz[i / 2]) | (b[i] << (8 * (i % 2))));
  return xyz;
}

std::vector<uint8_t> varint(uint64_t v) {
  std::vector<uint8_t> b;
  while (v >= 0x80) b.push_back(static_cast<uint8_t>(v | 0x80)), v >>= 7;
  b.push_back(static_cast<uint8_t>(v));
  return b;
}

std::vector<uint8_t> header(SphereCoding c, int step, uint32_t n) {
  std::vector<uint8_t> b{static_cast<uint8_t>(c), static_cast<uint8_t>(step)};
  while (n >= 0x80) b.push_back(static_cast<uint8_t>(n | 0x80)), n >>= 7;
  b.push_back(static_cast<uint8_t>(n));
  return b;
}

std::vector<uint8_t> zstd_frame(const std::vector<uint8_t>& content) {
  std::vector<uint8_t> out(ZSTD_compressBound(content.size()));
  out.resize(ZSTD_compress(out.data(), out.size(), content.data(), content.size(), 3));
  return out;
}

std::vector<uint8_t> cat(std::vector<uint8_t> a, const std::vector<uint8_t>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

void expect_refused(const std::vector<uint8_t>& bytes, PayloadCheck check, const char* what) {
  const DecodedChunk d = decode_chunk_payload(as_payload(bytes), 1000, kMaxChunkPoints);
  ASSERT_TRUE(d.error) << what;
  EXPECT_EQ(d.error->check, check) << what << ": got " << to_string(d.error->check);
  EXPECT_TRUE(d.xyz.empty()) << what;
}

}  // namespace

TEST(TransportCodec, DecoderRefusesHostilePayloads) {
  using C = SphereCoding;
  // An honest payload first: 10 points at the centre (the Morton code of q = 0, then 9 zero
  // deltas) decode.
  std::vector<uint8_t> deltas = varint(uint64_t{7} << 45);
  deltas.resize(deltas.size() + 9, 0);
  const DecodedChunk ok = decode_chunk_payload(as_payload(cat(header(C::morton_zstd, 8, 10), zstd_frame(deltas))), 1000, kMaxChunkPoints);
  ASSERT_FALSE(ok.error) << to_string(ok.error->check);
  EXPECT_EQ(ok.xyz, std::vector<int16_t>(30, 0));

  expect_refused({}, PayloadCheck::header, "empty");
  expect_refused({9, 8, 1, 0}, PayloadCheck::header, "unknown coding");
  expect_refused(cat(header(C::bitpack, 1, 1), {4, 0, 0}), PayloadCheck::step, "step 1");
  expect_refused(cat(header(C::bitpack, 8, 0), {4, 0, 0}), PayloadCheck::count, "no point");
  expect_refused(cat(header(C::bitpack, 8, kMaxChunkPoints + 1), {4, 0, 0}), PayloadCheck::count, "too many points");
  expect_refused({1, 8, 0x80, 0x80, 0x80, 0x01}, PayloadCheck::count, "4-byte varint");
  expect_refused(cat(header(C::bitpack, 8, 2), {0, 0, 0}), PayloadCheck::bits, "0 bits");
  expect_refused(cat(header(C::bitpack, 8, 2), {16, 0, 0}), PayloadCheck::bits, "16 bits");
  expect_refused(cat(header(C::bitpack, 8, 100), {8, 1, 2, 3}), PayloadCheck::truncated, "short body");
  // 8 bits, zigzag 255 = -128 steps of 255 units: beyond 32000 units.
  expect_refused(cat(header(C::bitpack, 255, 1), {8, 255, 0, 0}), PayloadCheck::range, "offset beyond range");
  // Bits set beyond the last value.
  expect_refused(cat(header(C::bitpack, 8, 1), {4, 0x00, 0xF0}), PayloadCheck::body, "stray bits");
  expect_refused(cat(cat(header(C::bitpack, 8, 1), {8, 0, 0, 0}), std::vector<uint8_t>(6, 0)), PayloadCheck::padding,
                 "six bytes of padding");
  expect_refused(cat(cat(header(C::bitpack, 8, 1), {8, 0, 0, 0}), {0, 7}), PayloadCheck::padding, "non-zero padding");

  // zstd frames: a bomb (a small frame declaring far more than n points can take), a frame
  // without a declared size (streamed), a truncated one, one that is not zstd at all.
  const std::vector<uint8_t> bomb = zstd_frame(std::vector<uint8_t>(1 << 20, 0));
  ASSERT_LT(bomb.size(), 200u);
  expect_refused(cat(header(C::morton_zstd, 8, 10), bomb), PayloadCheck::frame_size, "bomb");
  expect_refused(cat(header(C::quant_zstd, 8, 10), zstd_frame(std::vector<uint8_t>(59, 0))), PayloadCheck::frame_size,
                 "quant frame one byte short");
  {
    ZSTD_CCtx* cctx = ZSTD_createCCtx();
    std::vector<uint8_t> in(10, 1), out(256);
    ZSTD_inBuffer ib{in.data(), in.size(), 0};
    ZSTD_outBuffer ob{out.data(), out.size(), 0};
    ZSTD_compressStream2(cctx, &ob, &ib, ZSTD_e_continue);  // no pledged size: unknown content size
    while (ZSTD_compressStream2(cctx, &ob, &ib, ZSTD_e_end) != 0) {}
    ZSTD_freeCCtx(cctx);
    out.resize(ob.pos);
    expect_refused(cat(header(C::morton_zstd, 8, 10), out), PayloadCheck::frame, "no content size");
  }
  auto cut = zstd_frame(deltas);
  cut.resize(cut.size() - 3);
  expect_refused(cat(header(C::morton_zstd, 8, 10), cut), PayloadCheck::frame, "truncated frame");
  expect_refused(cat(header(C::morton_zstd, 8, 10), {1, 2, 3, 4, 5, 6, 7, 8}), PayloadCheck::frame, "not zstd");
  // Content of the right size but not what it should be.
  expect_refused(cat(header(C::morton_zstd, 8, 10), zstd_frame(std::vector<uint8_t>(10, 0x80))), PayloadCheck::body,
                 "varints running off the end");
  expect_refused(cat(header(C::morton_zstd, 8, 10), zstd_frame(cat(deltas, {0}))), PayloadCheck::body,
                 "a byte after the last varint");
  std::vector<uint8_t> huge{0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x7F};  // a 49-bit Morton delta
  expect_refused(cat(header(C::morton_zstd, 8, 1), zstd_frame(huge)), PayloadCheck::range, "Morton code beyond 48 bits");
  std::vector<uint8_t> far{0x80, 0xE8, 0x07, 0, 0};  // zigzag 128000: 64000 steps
  expect_refused(cat(header(C::delta_zstd, 8, 1), zstd_frame(far)), PayloadCheck::range, "delta beyond range");
}

// Through the reassembler: a hostile payload with a correct crc is refused and stores nothing.
TEST(TransportCodec, ReassemblerRefusesUndecodablePayload) {
  const auto cloud = random_ball(3000, Eigen::Vector3d::Zero(), 10.f, 5);
  auto chunks = encode_submap(cloud, Eigen::Vector3d::Zero(), 10.f, req(8), 1000);
  ASSERT_EQ(chunks.size(), 3u);
  SubmapReassembler re(8);
  auto c = chunks[0];
  c.xyz = as_payload(cat(header(SphereCoding::morton_zstd, 8, 10), zstd_frame(std::vector<uint8_t>(1 << 20, 0))));
  c.crc32 = chunk_crc32(c.xyz);
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::bad_payload);
  ASSERT_TRUE(re.last_payload_error());
  EXPECT_EQ(re.last_payload_error()->check, PayloadCheck::frame_size);
  EXPECT_FALSE(re.started());
  for (const auto& k : chunks) EXPECT_EQ(re.add(k), SubmapReassembler::Add::accepted);
  EXPECT_TRUE(re.complete());
  EXPECT_EQ(re.rejected(), 1u);
}
