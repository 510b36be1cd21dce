// estimate_sensor and thin_to_beams on synthetic ring scans and on the real scans.
#include "core/io/sequence.hpp"
#include "core/scan/sensor.hpp"
#include "test_util.hpp"

#include <cmath>

namespace frame {
namespace {

// Rings evenly in [vmin, vmax] deg at 4..20 m, 900 columns.
Cloud ring_scan(int beams, double vmin, double vmax) {
  Cloud c;
  for (int b = 0; b < beams; ++b) {
    const double e = (vmin + b * (vmax - vmin) / (beams - 1)) * M_PI / 180;
    for (int k = 0; k < 900; ++k) {
      const double a = 2 * M_PI * k / 900, r = 4.0 + 16.0 * (k % 37) / 37.0;
      c.emplace_back(static_cast<float>(r * std::cos(e) * std::cos(a)), static_cast<float>(r * std::cos(e) * std::sin(a)),
                     static_cast<float>(r * std::sin(e)));
    }
  }
  return c;
}

TEST(SensorSynthetic, EstimatesBeamsAndFov) {
  for (const auto& [beams, vmin, vmax] : std::vector<std::tuple<int, double, double>>{{16, -15, 15}, {32, -30, 10}, {64, -45, 45}}) {
    const SensorInfo s = estimate_sensor(ring_scan(beams, vmin, vmax));
    EXPECT_EQ(s.beams, beams);
    EXPECT_NEAR(s.vfov_min_deg, vmin, 0.2);
    EXPECT_NEAR(s.vfov_max_deg, vmax, 0.2);
    EXPECT_TRUE(s.estimated);
  }
}

TEST(SensorSynthetic, ThinKeepsWholeRingsInsideTheFov) {
  // Rings 0.5 deg apart: every 2 deg simulated beam has a dense ring of its own.
  const Cloud dense = ring_scan(121, -30, 30);
  const Cloud thin = thin_to_beams(dense, 16, -15, 15);
  const SensorInfo s = estimate_sensor(thin);
  EXPECT_EQ(s.beams, 16);
  EXPECT_NEAR(s.vfov_min_deg, -15, 1.0);
  EXPECT_NEAR(s.vfov_max_deg, 15, 1.0);
  EXPECT_EQ(thin.size(), 16u * 900u);  // each simulated beam is one whole dense ring
  for (const auto& p : thin) EXPECT_LE(std::abs(elevation_deg(p)), 15.8);
}

TEST(SensorSynthetic, NoRingStructure) {
  EXPECT_TRUE(thin_to_beams({}, 16, -15, 15).empty());
  EXPECT_EQ(estimate_sensor({}).beams, 0);
}

TEST(SensorReal, BalmAndKittiAre64Beams) {
  FRAME_REQUIRE_DATA("balm/velodyne");
  const SensorInfo balm = estimate_sensor(load_cloud(test::data_path("balm/velodyne/000000.bin")));
  EXPECT_NEAR(balm.beams, 64, 8);
  EXPECT_NEAR(balm.vfov_min_deg, -45, 2);
  EXPECT_NEAR(balm.vfov_max_deg, 45, 2);
  FRAME_REQUIRE_DATA("kitti00/scans");
  const SensorInfo kitti = estimate_sensor(load_cloud(test::data_path("kitti00/scans/000094.bin")));
  EXPECT_NEAR(kitti.beams, 64, 8);
  EXPECT_NEAR(kitti.vfov_min_deg, -24.3, 1.5);
  EXPECT_NEAR(kitti.vfov_max_deg, 2.5, 1.5);
  const Cloud thin = thin_to_beams(load_cloud(test::data_path("kitti00/scans/000094.bin")), 16, -15, 15);
  const SensorInfo k16 = estimate_sensor(thin);
  EXPECT_NEAR(k16.vfov_min_deg, -15, 1.0);  // the HDL-64 sees nothing above ~+3 deg
  EXPECT_LT(k16.vfov_max_deg, 4.0);
}

TEST(SensorReal, ThinnedBalmLooksLikeA16BeamSensor) {
  FRAME_REQUIRE_DATA("balm/velodyne");
  const Cloud dense = load_cloud(test::data_path("balm/velodyne/000000.bin"));
  for (const auto& [vmin, vmax] : std::vector<std::pair<double, double>>{{-15, 15}, {-10, 10}}) {
    const Cloud thin = thin_to_beams(dense, 16, vmin, vmax);
    const SensorInfo s = estimate_sensor(thin);
    // balm's rings are ~1.43 deg apart, so 2 deg beams snap to rings 1.43 or 2.86 deg apart:
    // the spacing, hence the beam count, of the result is only roughly 16.
    EXPECT_GE(s.beams, 10) << vmax;
    EXPECT_LE(s.beams, 26) << vmax;
    EXPECT_NEAR(s.vfov_min_deg, vmin, 1.5);
    EXPECT_NEAR(s.vfov_max_deg, vmax, 1.5);
    // About a quarter of the dense scan's 64 rings.
    EXPECT_GT(thin.size(), dense.size() / 8);
    EXPECT_LT(thin.size(), dense.size() / 2);
  }
}

}  // namespace
}  // namespace frame
