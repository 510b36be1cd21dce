// The simulator's world, sensors and trajectories: deterministic, as specified, gravity-aligned.
#include "sim/simulate.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

namespace frame::sim {
namespace {

SimConfig small_config() {
  SimConfig c;
  c.world.length_m = 600;
  c.robots = 2;
  c.keyframes = 12;
  c.keyframe_spacing_m = 2.0;
  c.seed = 11;
  return c;
}

TEST(SimWorld, MineHasTunnelsJunctionsAndAChamber) {
  WorldConfig wc;
  wc.length_m = 1500;
  wc.seed = 3;
  const SimWorld w = make_world(wc);
  EXPECT_GE(w.total_length_m(), 0.9 * wc.length_m);
  int junctions = 0, chambers = 0;
  for (const auto& n : w.nodes) junctions += n.tunnels.size() >= 3;
  for (const auto& t : w.tunnels) {
    chambers += t.chamber;
    if (!t.chamber) {
      EXPECT_GE(t.width, 3.0);
      EXPECT_LE(t.width, 10.0);
      EXPECT_GE(t.height, 3.0);
      EXPECT_LE(t.height, 6.0);
    }
  }
  EXPECT_GE(junctions, 3);
  EXPECT_EQ(chambers, 1);
  // Free space at a tunnel's centre, rock far outside.
  const Tunnel& t = w.tunnels[0];
  EXPECT_GT(clearance(w, 0.5 * (t.a + t.b) + Eigen::Vector3d(0, 0, 1.5)), 0.5);
  EXPECT_LT(clearance(w, 0.5 * (t.a + t.b) + Eigen::Vector3d(0, 0, -3)), 0.0);
}

TEST(SimWorld, WallsAreRough) {
  WorldConfig wc;
  wc.seed = 5;
  const SimWorld w = make_world(wc);
  const Tunnel& t = w.tunnels[1];
  const Eigen::Vector3d mid = 0.5 * (t.a + t.b) + Eigen::Vector3d(0, 0, 1.5);
  const Eigen::Vector3d side(-t.dir2.y(), t.dir2.x(), 0);
  // Distance to the side wall along the tunnel varies by more than the range noise.
  double lo = 1e9, hi = -1e9;
  for (int i = -10; i <= 10; ++i) {
    const Eigen::Vector3d o = mid + Eigen::Vector3d(t.dir2.x(), t.dir2.y(), 0) * (0.5 * i);
    const double r = raycast(w, o, side, 50);
    ASSERT_GT(r, 0);
    lo = std::min(lo, r), hi = std::max(hi, r);
  }
  EXPECT_GT(hi - lo, 0.05);
  EXPECT_LT(hi - lo, 1.5);
}

TEST(SimWorld, CorridorsAreLongAndNarrow) {
  WorldConfig wc;
  wc.type = WorldType::Corridors;
  wc.length_m = 800;
  const SimWorld w = make_world(wc);
  EXPECT_GE(w.total_length_m(), 0.9 * wc.length_m);
  for (const auto& t : w.tunnels)
    if (!t.chamber) {
      EXPECT_LE(t.width, 3.0);
    }
}

TEST(SimLidar, ModelsAsSpecified) {
  struct Spec { const char* name; int beams; double lo, hi; };
  for (const Spec s : {Spec{"vlp16", 16, -15, 15}, Spec{"vlp16-hires", 16, -10, 10}, Spec{"os1-64", 64, -22.5, 22.5},
                       Spec{"os0-128", 128, -45, 45}}) {
    const LidarModel m = lidar_model(s.name);
    EXPECT_EQ(m.beams, s.beams) << s.name;
    EXPECT_DOUBLE_EQ(m.elevation_deg(0), s.lo) << s.name;
    EXPECT_DOUBLE_EQ(m.elevation_deg(m.beams - 1), s.hi) << s.name;
  }
  EXPECT_THROW(lidar_model("hdl64"), std::invalid_argument);
}

TEST(SimLidar, ScanElevationsMatchTheBeams) {
  SimConfig c = small_config();
  c.sensors = {"vlp16-hires", "os1-64"};
  c.range_noise_m = 0.0;
  c.keyframes = 3;
  const SimOutput s = simulate(c);
  for (const auto& r : s.robots) {
    std::set<int> rings;
    for (const auto& p : r.scans[1].points) {
      const double el = std::atan2(p.z(), std::hypot(p.x(), p.y())) * 180 / M_PI;
      const double idx = (el - r.lidar.vfov_min_deg) / (r.lidar.vfov_max_deg - r.lidar.vfov_min_deg) * (r.lidar.beams - 1);
      EXPECT_NEAR(idx, std::round(idx), 1e-3);
      rings.insert(static_cast<int>(std::lround(idx)));
    }
    EXPECT_GE(static_cast<int>(rings.size()), r.lidar.beams * 3 / 4) << r.lidar.name;
    EXPECT_GT(r.scans[1].points.size(), 0.5 * r.lidar.beams * r.lidar.columns()) << r.lidar.name;
  }
}

TEST(SimTrajectory, FirstPoseIsTheMapOriginGravityAligned) {
  SimConfig c = small_config();
  c.robots = 3;
  c.platforms = {"ground", "aerial"};
  const SimOutput s = plan_simulation(c);
  for (const auto& r : s.robots) {
    const Pose& T0 = r.poses_gt[0];
    EXPECT_LT(T0.translation().norm(), 1e-9);
    const Eigen::Vector3d x = T0.linear().col(0);
    EXPECT_NEAR(std::atan2(x.y(), x.x()), 0.0, 1e-9);
    // The map frame is gravity-aligned: T_world_robot has no roll or pitch.
    EXPECT_NEAR(r.T_world_robot.linear()(2, 2), 1.0, 1e-12);
    // Roll and pitch: gentle on the ground, larger in the air, never beyond ~20 deg.
    double max_tilt = 0;
    for (const auto& T : r.poses_gt) max_tilt = std::max(max_tilt, std::acos(std::clamp(T.linear()(2, 2), -1.0, 1.0)));
    max_tilt *= 180 / M_PI;
    if (r.platform == Platform::Ground) EXPECT_LT(max_tilt, 8.0);
    else EXPECT_LT(max_tilt, 21.0);
  }
}

TEST(SimTrajectory, KeyframeSpacingAndHeights) {
  SimConfig c = small_config();
  c.keyframes = 40;
  c.keyframe_spacing_m = 1.0;
  c.platforms = {"ground", "aerial"};
  const SimOutput s = plan_simulation(c);
  for (const auto& r : s.robots) {
    double total = 0;
    for (size_t k = 1; k < r.poses_gt.size(); ++k)
      total += (r.poses_gt[k].translation() - r.poses_gt[k - 1].translation()).norm();
    EXPECT_NEAR(total / (r.poses_gt.size() - 1), 1.0, 0.5);
    for (size_t k = 0; k < r.poses_gt.size(); ++k) {
      const Eigen::Vector3d p = r.T_world_sensor(k).translation();
      const double down = raycast(s.world, p, Eigen::Vector3d(0, 0, -1), 20);
      ASSERT_GT(down, 0);
      if (r.platform == Platform::Ground) {
        EXPECT_GT(down, 0.2);
        EXPECT_LT(down, 0.9);
      } else {
        EXPECT_GT(down, 0.5);
        EXPECT_LT(down, 3.5);
      }
    }
  }
}

TEST(SimDeterminism, SameSeedSameOutput) {
  const SimConfig c = small_config();
  const SimOutput a = simulate(c), b = simulate(c);
  ASSERT_EQ(a.robots.size(), b.robots.size());
  for (size_t r = 0; r < a.robots.size(); ++r) {
    EXPECT_TRUE(a.robots[r].T_world_robot.isApprox(b.robots[r].T_world_robot, 0));
    for (size_t k = 0; k < a.robots[r].scans.size(); ++k) {
      EXPECT_TRUE(a.robots[r].poses[k].isApprox(b.robots[r].poses[k], 0));
      ASSERT_EQ(a.robots[r].scans[k].points.size(), b.robots[r].scans[k].points.size());
      for (size_t i = 0; i < a.robots[r].scans[k].points.size(); ++i)
        ASSERT_EQ(a.robots[r].scans[k].points[i], b.robots[r].scans[k].points[i]);
    }
  }
  SimConfig other = c;
  other.seed = c.seed + 1;
  const SimOutput d = plan_simulation(other);
  EXPECT_FALSE(d.robots[0].T_world_robot.isApprox(a.robots[0].T_world_robot, 1e-6) &&
               d.world.tunnels.size() == a.world.tunnels.size());
}

TEST(SimDeterminism, RenderIsIndependentOfThreading) {
  const SimConfig c = small_config();
  const SimOutput s = plan_simulation(c);
  const SimScan a = render_robot_scan(s, 0, 3, true), b = render_robot_scan(s, 0, 3, false);
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) ASSERT_EQ(a.points[i], b.points[i]);
}

TEST(SimConfigCheck, BadConfigsThrow) {
  SimConfig c = small_config();
  c.robots = 0;
  EXPECT_THROW(validate(c), std::invalid_argument);
  c = small_config();
  c.overlap = 1.0;
  EXPECT_THROW(validate(c), std::invalid_argument);
  c = small_config();
  c.sensors = {"vlp32"};
  EXPECT_THROW(validate(c), std::invalid_argument);
  c = small_config();
  c.platforms = {"boat"};
  EXPECT_THROW(validate(c), std::invalid_argument);
  c = small_config();
  c.names = {"a", "a"};
  EXPECT_THROW(validate(c), std::invalid_argument);
}

}  // namespace
}  // namespace frame::sim
