// Submap codec: round trip, corrupt/inconsistent chunks, duplicates and missing chunks.
#include <gtest/gtest.h>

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

}  // namespace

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

TEST(TransportCodec, RoundTripWithinHalfScale) {
  for (float radius : {10.f, 32.f, 50.f, 120.f}) {
    const Eigen::Vector3d center(1234.5, -678.25, 12.0);
    auto cloud = random_ball(40000, center, radius, 7);
    // Points outside the sphere are dropped.
    cloud.push_back(center.cast<float>() + Eigen::Vector3f(radius * 1.5f, 0, 0));
    auto r = req(3);
    const auto chunks = encode_submap(cloud, center, radius, r, 16384);
    ASSERT_EQ(chunks.size(), 3u);
    SubmapReassembler re(3);
    for (const auto& c : chunks) {
      EXPECT_LE(c.xyz.size(), 3u * 16384u);
      EXPECT_EQ(c.total_points, 40000u);
      EXPECT_EQ(re.add(c), SubmapReassembler::Add::accepted);
    }
    ASSERT_TRUE(re.complete());
    const auto back = re.points();
    ASSERT_EQ(back.size(), 40000u);
    const double scale = submap_scale(radius);
    double worst = 0;
    for (std::size_t i = 0; i < back.size(); ++i)
      worst = std::max(worst, static_cast<double>((back[i] - cloud[i]).cwiseAbs().maxCoeff()));
    // Half a step plus float rounding of map-frame coordinates near 1000 m.
    EXPECT_LE(worst, scale / 2 + 2e-4) << "radius " << radius;
  }
}

TEST(TransportCodec, SizeBoundRespected) {
  const auto cloud = random_ball(100000, Eigen::Vector3d::Zero(), 30.f, 1);
  const auto chunks = encode_submap(cloud, Eigen::Vector3d::Zero(), 30.f, req(1), 100000);
  ASSERT_EQ(chunks.size(), 7u);  // clamped to kMaxChunkPoints
  std::size_t n = 0;
  for (const auto& c : chunks) {
    EXPECT_LE(c.xyz.size() / 3, kMaxChunkPoints);
    EXPECT_EQ(c.chunk_count, 7u);
    EXPECT_LT(wire_bytes(c), 110000u);
    EXPECT_GT(wire_bytes(c), c.xyz.size() * 2);
    n += c.xyz.size() / 3;
  }
  EXPECT_EQ(n, 100000u);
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
  // A chunk claiming more points than the total allows: invalid on its own...
  c = chunks[1];
  c.xyz.insert(c.xyz.end(), chunks[0].xyz.begin(), chunks[0].xyz.end());
  c.xyz.insert(c.xyz.end(), chunks[0].xyz.begin(), chunks[0].xyz.end());
  c.crc32 = chunk_crc32(c.xyz);
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::invalid);
  EXPECT_EQ(re.last_rejection()->check, WireCheck::chunk_points);
  // ...and, within the total but beyond what the other chunks leave, inconsistent.
  c = chunks[1];
  c.xyz.insert(c.xyz.end(), chunks[0].xyz.begin(), chunks[0].xyz.end());
  c.crc32 = chunk_crc32(c.xyz);
  EXPECT_EQ(re.add(c), SubmapReassembler::Add::inconsistent);
  EXPECT_EQ(re.chunks_received(), 1u);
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
  EXPECT_LE((re.points()[0] - cloud[0]).norm(), 0.002f);
  EXPECT_LE((re.points()[9999] - cloud[9999]).norm(), 0.002f);
}
