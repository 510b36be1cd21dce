// Voxel maps and spheres: the sphere is exactly the map points within r, whatever the map.
#include "core/submap/voxel.hpp"
#include "test_util.hpp"

#include <algorithm>
#include <limits>
#include <random>

namespace frame {
namespace {

TEST(VoxelMap, OnePointAVoxelAtTheCentroid) {
  VoxelMap m(1.0);
  m.insert(Cloud{{0.2f, 0.2f, 0.2f}, {0.4f, 0.4f, 0.4f}, {1.5f, 0.5f, 0.5f}});
  EXPECT_EQ(m.size(), 2u);
  auto pts = m.points();
  std::sort(pts.begin(), pts.end(), [](auto& a, auto& b) { return a.x() < b.x(); });
  EXPECT_NEAR(pts[0].x(), 0.3f, 1e-6);
  EXPECT_THROW(VoxelMap(0.0), std::invalid_argument);
}

TEST(VoxelMap, InsertWithPoseMovesTheScan) {
  VoxelMap m(0.1);
  Pose T = Pose::Identity();
  T.linear() = Rz(M_PI / 2);
  T.translation() = Eigen::Vector3d(10, 0, 0);
  m.insert(Cloud{{1.0f, 0.0f, 0.0f}}, T);
  const auto p = m.points().front();
  EXPECT_NEAR(p.x(), 10.0f, 0.06f);
  EXPECT_NEAR(p.y(), 1.0f, 0.06f);
}

TEST(VoxelMap, SphereMatchesBruteForce) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-60.f, 60.f);
  Cloud pts(200000);
  for (auto& p : pts) p = {u(rng), u(rng), u(rng) * 0.1f};
  VoxelMap m(0.2);
  m.insert(pts);
  const Cloud all = m.points();
  for (const Eigen::Vector3d& c : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(37.3, -12.9, 1.0), Eigen::Vector3d(59, 59, 0)}) {
    for (const double r : {3.0, 10.0, 15.0}) {
      size_t expected = 0;
      for (const auto& p : all) expected += (p.cast<double>() - c).squaredNorm() <= r * r;
      const Cloud s = m.sphere(c, r);
      EXPECT_EQ(s.size(), expected) << "r=" << r << " at " << c.transpose();
      for (const auto& p : s) EXPECT_LE((p.cast<double>() - c).norm(), r + 1e-4);
    }
  }
}

TEST(VoxelDownsample, BoundsPointSpacing) {
  Cloud dense;
  for (int i = 0; i < 1000; ++i) dense.emplace_back(i * 0.01f, 0.0f, 0.0f);
  EXPECT_EQ(voxel_downsample(dense, 0.5).size(), 20u);
  EXPECT_EQ(voxel_downsample(dense, 0.0).size(), dense.size());
}

}  // namespace
}  // namespace frame

namespace frame {
namespace {

// The voxel table marks an empty slot with zero bytes (fresh calloc pages, never filled):
// the map's first chunk (id 0) must not read as empty, through growth and in a copy.
// Every other voxel, by the parity of its coordinates: on a downsampled plane every dropped
// point has a kept one a voxel away along each in-plane axis, and the order is kept.
TEST(ThinCheckerboard, KeepsEveryOtherVoxelEvenlyAndInOrder) {
  const double voxel = 0.5;
  Cloud plane;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 30; ++j) plane.emplace_back(0.25f + 0.5f * i, 0.25f + 0.5f * j, 1.3f);
  const Cloud thin = thin_checkerboard(plane, voxel);
  EXPECT_EQ(thin.size(), plane.size() / 2);
  const auto parity = [&](const Eigen::Vector3f& p) {
    return (floor_to_int(p.x() / 0.5f) + floor_to_int(p.y() / 0.5f) + floor_to_int(p.z() / 0.5f)) & 1;
  };
  size_t next = 0;  // kept points appear in the input's order
  for (const Eigen::Vector3f& p : plane) {
    const bool kept = next < thin.size() && thin[next] == p;
    if (kept) ++next;
    EXPECT_EQ(kept, parity(p) == 0) << p.transpose();
    if (kept) continue;
    for (const Eigen::Vector3f& d : {Eigen::Vector3f(0.5f, 0, 0), Eigen::Vector3f(0, 0.5f, 0)})
      for (const Eigen::Vector3f& q : {Eigen::Vector3f(p + d), Eigen::Vector3f(p - d)})
        if (q.x() < 20.0f && q.y() < 15.0f && q.x() > 0.0f && q.y() > 0.0f) {
          EXPECT_TRUE(std::find(thin.begin(), thin.end(), q) != thin.end()) << "no kept neighbour of " << p.transpose();
        }
  }
  EXPECT_EQ(next, thin.size());
}

TEST(ThinCheckerboard, DropsNonFinitePointsAndRefusesABadVoxel) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  const Cloud in{{0.1f, 0.1f, 0.1f}, {nan, 0.0f, 0.0f}, {inf, 0.0f, 0.0f}, {1e30f, 0.0f, 0.0f}, {0.1f, 0.1f, 1.1f}};
  const Cloud out = thin_checkerboard(in, 1.0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0], in[0]);
  EXPECT_THROW(thin_checkerboard(in, 0.0), std::invalid_argument);
  EXPECT_THROW(thin_checkerboard(in, -1.0), std::invalid_argument);
  EXPECT_THROW(thin_checkerboard(in, std::numeric_limits<double>::quiet_NaN()), std::invalid_argument);
  EXPECT_TRUE(thin_checkerboard(Cloud{}, 1.0).empty());
}

TEST(VoxelMap, FirstChunkSurvivesTableGrowth) {
  VoxelMap m(0.1);
  Cloud pts;  // 20 x 20 x 15 = 6000 voxels inside one 4 m chunk: the table grows 1024 -> 16384
  for (int x = 0; x < 20; ++x)
    for (int y = 0; y < 20; ++y)
      for (int z = 0; z < 15; ++z) pts.emplace_back(0.05f + 0.1f * x, 0.05f + 0.1f * y, 0.05f + 0.1f * z);
  m.insert(pts);
  m.insert(pts);  // every voxel found again, none added
  EXPECT_EQ(m.size(), pts.size());
  const VoxelMap copy = m;
  for (const auto& p : pts) {
    ASSERT_TRUE(m.occupied_near(p, 0.01f)) << p.transpose();
    ASSERT_TRUE(copy.occupied_near(p, 0.01f)) << p.transpose();
  }
  EXPECT_FALSE(m.occupied_near(Eigen::Vector3f(10.0f, 10.0f, 10.0f), 0.05f));
  EXPECT_EQ(m.sphere(Eigen::Vector3d(1.0, 1.0, 0.75), 10.0).size(), pts.size());
}

// reserve() sizes the index once: the voxels it was sized for go in without a growth, and
// the map is bit for bit the one grown from empty (points, their order, spheres).
TEST(VoxelMap, ReserveSizesTheIndexOnceAndKeepsTheMap) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-40.0f, 40.0f);
  Cloud pts;
  for (int i = 0; i < 60000; ++i) pts.emplace_back(u(rng), u(rng), 0.1f * u(rng));
  VoxelMap grown(0.1), reserved(0.1);
  reserved.reserve(2 * pts.size());  // more than it will hold, as the loaders' estimate may be
  const size_t capacity = reserved.capacity();
  EXPECT_GE(capacity, 2 * pts.size());
  for (size_t b = 0; b < pts.size(); b += 5000) {
    const Cloud part(pts.begin() + static_cast<long>(b), pts.begin() + static_cast<long>(b + 5000));
    grown.insert(part);
    reserved.insert(part);
  }
  EXPECT_EQ(reserved.capacity(), capacity);  // no growth
  EXPECT_LT(grown.capacity(), capacity);     // grown only to what it holds
  ASSERT_EQ(grown.size(), reserved.size());
  ASSERT_GT(grown.size(), 50000u);
  EXPECT_EQ(grown.points(), reserved.points());
  EXPECT_EQ(grown.sphere(Eigen::Vector3d(3.0, -2.0, 0.5), 12.0), reserved.sphere(Eigen::Vector3d(3.0, -2.0, 0.5), 12.0));
  for (size_t i = 0; i < pts.size(); i += 97) ASSERT_TRUE(reserved.occupied_near(pts[i], 0.18f)) << i;
  reserved.reserve(10);  // never shrinks
  EXPECT_EQ(reserved.capacity(), capacity);
}

// Tables of kHugePageTableBytes and more are whole 2 MB pages, aligned for the kernel's
// transparent huge pages, and zero; smaller ones zero too.
TEST(ZeroedTable, LargeTablesAreHugePageAlignedAndZero) {
  for (const size_t bytes : {size_t{4096} + 8, kHugePageTableBytes, kHugePageTableBytes + 12345}) {
    auto* p = static_cast<unsigned char*>(allocate_zeroed_table(bytes));
    ASSERT_NE(p, nullptr);
    if (bytes >= kHugePageTableBytes) {
      EXPECT_EQ(reinterpret_cast<uintptr_t>(p) % (uintptr_t{2} << 20), 0u) << bytes;
    }
    EXPECT_TRUE(std::all_of(p, p + bytes, [](unsigned char c) { return c == 0; })) << bytes;
    p[0] = p[bytes - 1] = 1;  // the whole block is writable
    free_zeroed_table(p, bytes);
  }
}

TEST(VoxelMap, CopiesAreIndependent) {
  VoxelMap a(0.5);
  a.insert(Cloud{{0.1f, 0.1f, 0.1f}});
  VoxelMap b = a;
  b.insert(Cloud{{0.2f, 0.2f, 0.2f}, {5.0f, 5.0f, 5.0f}});
  EXPECT_EQ(a.size(), 1u);
  EXPECT_EQ(b.size(), 2u);
  EXPECT_NEAR(a.points().front().x(), 0.1f, 1e-6);
  a = b;
  b.insert(Cloud{{9.0f, 9.0f, 9.0f}});
  EXPECT_EQ(a.size(), 2u);
  EXPECT_EQ(a.sphere(Eigen::Vector3d::Zero(), 20.0).size(), 2u);
}

}  // namespace
}  // namespace frame

namespace frame {
namespace {

// The loaders' path (prepare on worker threads, insert serially) builds the same map as a
// plain insert, also past many index growths; a scan prepared for another voxel size is
// refused, never inserted under the wrong keys.
TEST(VoxelMap, PreparedInsertEqualsInsertAndChecksTheVoxelSize) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-30.0f, 30.0f);
  Cloud scan(20000);
  for (auto& p : scan) p = Eigen::Vector3f(u(rng), u(rng), 0.1f * u(rng));
  scan.push_back(Eigen::Vector3f(std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f));
  Pose T = Pose::Identity();
  T.linear() = Rz(0.7);
  T.translation() = Eigen::Vector3d(3.0, -2.0, 0.5);
  VoxelMap a(0.1), b(0.1);
  for (int k = 0; k < 5; ++k) {
    a.insert(scan, T);
    b.insert(b.prepare(scan, T));
  }
  ASSERT_GT(a.size(), 10000u);
  EXPECT_EQ(a.size(), b.size());
  const Cloud pa = a.points(), pb = b.points();
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(pa[i].isApprox(pb[i], 1e-6f)) << i;
  for (const auto& p : pa) ASSERT_TRUE(b.occupied_near(p, 0.01f));
  VoxelMap coarse(0.5);
  EXPECT_THROW(b.insert(coarse.prepare(scan, T)), std::invalid_argument);
  EXPECT_EQ(b.size(), a.size());
}

}  // namespace
}  // namespace frame

namespace frame {
namespace {

// The merge cuts its spheres with downsampled_sphere(): it must give exactly what cutting
// the sphere and downsampling it gives, the same points in the same order (the fits
// downstream depend on the order), also for voxels finer than the map's and spheres
// reaching past the map. Non-finite points are dropped by either path of voxel_downsample.
TEST(VoxelMap, DownsampledSphereEqualsDownsamplingTheSphere) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-40.0f, 40.0f);
  Cloud pts(150000);
  for (auto& p : pts) p = Eigen::Vector3f(u(rng), u(rng), 0.2f * u(rng));
  VoxelMap m(0.1);
  m.insert(pts);
  for (const Eigen::Vector3d& c : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(31.5, -22.25, 2.0)})
    for (const double r : {10.0, 25.0})
      for (const double voxel : {0.05, 0.25, 0.5 / std::sqrt(2.0)}) {
        const Cloud expected = voxel_downsample(m.sphere(c, r), voxel);
        const Cloud got = m.downsampled_sphere(c, r, voxel);
        ASSERT_GT(expected.size(), 100u);
        ASSERT_EQ(got.size(), expected.size()) << "r=" << r << " voxel=" << voxel;
        for (size_t i = 0; i < got.size(); ++i) ASSERT_EQ(got[i], expected[i]) << i;
      }
  // voxel 0: the sphere itself.
  EXPECT_EQ(m.downsampled_sphere(Eigen::Vector3d::Zero(), 5.0, 0.0), m.sphere(Eigen::Vector3d::Zero(), 5.0));

  // voxel_downsample (keys computed a block at a time) and the loaders' prepared insertion
  // build the same grid, point for point and in the same order.
  Cloud with_nan = pts;
  with_nan.insert(with_nan.begin() + 5000, Eigen::Vector3f(std::numeric_limits<float>::quiet_NaN(), 1.0f, 1.0f));
  with_nan.push_back(Eigen::Vector3f(1.0f, std::numeric_limits<float>::infinity(), 1.0f));
  VoxelMap prepared(0.3);
  prepared.insert(prepared.prepare(with_nan, Pose::Identity()));
  const Cloud a = prepared.points(), b = voxel_downsample(with_nan, 0.3);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a[i], b[i]) << i;
}

}  // namespace
}  // namespace frame
