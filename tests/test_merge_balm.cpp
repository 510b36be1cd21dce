// Two robots from the real balm sequence (A = scans 0-114, B = 115-176), B's frame moved
// by random yaws and translations: the merge must recover the transform, also when B is
// thinned to a 16-beam +-15 deg sensor; and balm against KITTI must be "no overlap".
#include "bench/scoreboard.hpp"
#include "core/io/frame_indexed.hpp"
#include "core/io/sequence.hpp"
#include "core/pipeline/offline.hpp"
#include "core/scan/sensor.hpp"
#include "test_util.hpp"

#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>

namespace frame {
namespace {

struct Robots {
  RobotMap a, b, b16;
  Pose T_a_b;  // reference: B's frame into A's frame
};

const Robots& balm_robots(const DescriptorBackend& backend) {
  static const Robots robots = [&] {
    Robots r;
    const Sequence seq = open_sequence(test::data_path("balm"));
    // Each robot's map frame is gravity-aligned at its first scan (position + yaw), as a
    // LIO SLAM's would be (data README).
    const Pose L0 = leveled_frame(seq.poses[0]);
    const Pose L115 = leveled_frame(seq.poses[115]);
    BuildOptions a;
    a.first = 0, a.last = 115, a.reframe = L0.inverse();
    BuildOptions b;
    b.first = 115, b.last = 177, b.reframe = L115.inverse();
    r.a = build_robot_map(seq, backend, a);
    r.b = build_robot_map(seq, backend, b);
    b.scan_filter = [](const Cloud& s) { return thin_to_beams(s, 16, -15.0, 15.0); };
    r.b16 = build_robot_map(seq, backend, b);
    r.T_a_b = L0.inverse() * L115;
    return r;
  }();
  return robots;
}

// recovered: within the 0.20 m / 1.0 deg. gross: a merge off by more than 0.5 m or
// 1 deg, the failure that must never happen (the reference itself is only consistent to
// about 0.1-0.2 m here, so results between 0.20 and 0.5 m are counted, not forbidden).
struct Tally {
  int recovered = 0, wrong = 0, gross = 0, no_overlap = 0;
  double worst_t = 0, worst_r = 0, max_ms = 0, sum_ms = 0;
};

Tally run_seeds(const RobotMap& a, const RobotMap& b, const Pose& T_a_b, const DescriptorBackend& backend) {
  const MergeConfig config;
  Tally t;
  for (int seed = 0; seed < 20; ++seed) {
    std::mt19937_64 rng(1000 + seed);
    const Pose X = scoreboard::random_frame(rng);  // B's frame moved: p_moved = X * p_b
    const RobotMap moved = transform_robot_map(b, X);
    const Pose truth = T_a_b * X.inverse();
    const MergeOutcome m = merge_robot_maps(a, moved, backend, config);
    t.max_ms = std::max(t.max_ms, m.timing.total_ms);
    t.sum_ms += m.timing.total_ms;
    if (m.status != MergeStatus::Merged) {
      ++t.no_overlap;
      std::cout << "seed " << seed << ": no overlap (" << describe(m.decision) << ")\n";
      continue;
    }
    const double te = translation_error(truth, m.T_own_peer), re = rotation_error_deg(truth, m.T_own_peer);
    // The error where the data is (at the matched peer keyframe), beside the one at the
    // peer map's origin (up to 100 m away), and the rotation error's axis.
    Eigen::Vector3d at = Eigen::Vector3d::Zero();
    for (const auto& k : moved.keyframes)
      if (k.keyframe == m.match.peer_keyframe) at = k.T_map_sensor.translation();
    const Eigen::AngleAxisd dR(truth.linear() * m.T_own_peer.linear().transpose());
    std::cout << "seed " << seed << ": T_e " << te << " m, R_e " << re << " deg, match " << m.match.own_keyframe
              << "/" << m.match.peer_keyframe << ", " << m.timing.total_ms << " ms; at the match "
              << (truth * at - m.T_own_peer * at).transpose() << " m, axis " << dR.axis().transpose() << ", |t_X| "
              << X.translation().norm() << " m\n";
    if (te <= 0.20 && re <= 1.0) {
      ++t.recovered;
      t.worst_t = std::max(t.worst_t, te), t.worst_r = std::max(t.worst_r, re);
    } else {
      ++t.wrong;
      t.gross += te > 0.5 || re > 1.0;
    }
  }
  std::cout << "recovered " << t.recovered << "/20, over 0.20 m " << t.wrong << " (gross " << t.gross << "), no overlap " << t.no_overlap
            << "; worst recovered T_e " << t.worst_t << " m, R_e " << t.worst_r << " deg; merge_total mean "
            << t.sum_ms / 20 << " ms, max " << t.max_ms << " ms\n";
  return t;
}

// Issue #2: robot A merged with `peer` (one of B's maps) moved by 20 random frames recovers at
// least 19 within 0.20 m / 1 deg, and publishes no gross merge.
void expect_recovers_random_frames(RobotMap Robots::*peer, const std::string& what) {
  const auto backend = make_descriptor_backend({});
  const Robots& r = balm_robots(*backend);
  const Tally t = run_seeds(r.a, r.*peer, r.T_a_b, *backend);
  EXPECT_GE(t.recovered, 19) << what;
  EXPECT_EQ(t.gross, 0) << what << ": a wrong transform published as a merge";
}

// Measured 20/20, worst 0.198 m.
TEST(MergeBalm, RecoversRandomFramesSameSensor) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  expect_recovers_random_frames(&Robots::b, "same sensor");
}

// A 16-beam +-15 deg peer. Its one right candidate is confirmed on a predicted sphere (no
// second candidate fits: the others lie in corridors), so this also tests that path.
TEST(MergeBalm, RecoversRandomFrames16BeamPeer) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  expect_recovers_random_frames(&Robots::b16, "16-beam peer");
}

// KITTI's seven scans (a street in Karlsruhe) as a robot: no place of it is in balm.
RobotMap kitti_robot(const DescriptorBackend& backend) {
  RobotMap robot;
  for (const IndexedPose& p : read_indexed_poses(test::data_path("kitti00/poses.txt"))) {
    const Cloud scan = load_cloud(indexed_scan_path(test::data_path("kitti00/scans"), p.frame));
    robot.map.insert(scan, p.T);
    robot.keyframes.push_back({p.frame, p.T, backend.compute(scan, p.T, estimate_sensor(scan))});
  }
  return robot;
}

TEST(MergeBalm, DifferentPlacesGiveNoOverlap) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  FRAME_REQUIRE_DATA("kitti00/poses.txt");
  const auto backend = make_descriptor_backend({});
  const Robots& r = balm_robots(*backend);
  const RobotMap kitti = kitti_robot(*backend);
  ASSERT_GE(kitti.keyframes.size(), 7u);
  const MergeConfig config;
  const MergeOutcome ab = merge_robot_maps(r.a, kitti, *backend, config);
  EXPECT_EQ(ab.status, MergeStatus::NoOverlap) << describe(ab.decision);
  const MergeOutcome ba = merge_robot_maps(kitti, r.b, *backend, config);
  EXPECT_EQ(ba.status, MergeStatus::NoOverlap) << describe(ba.decision);
  std::cout << "balm vs kitti: " << describe(ab.decision) << "\nkitti vs balm: " << describe(ba.decision) << "\n";
}

}  // namespace
}  // namespace frame
