// Predicted confirmations (core/pipeline/merge.cpp, confirmation_sites()) on a real balm
// split of the scoreboard's group whose nearest cross-robot keyframes are 4-6 m apart: the
// right lead stands alone once the context rule has refuted its rival (the tunnel slid
// 6.7 m along its axis), and every peer keyframe it maps onto the own map lies more than
// r/2 from the nearest own keyframe. Its confirmation is fitted there, where the own
// keyframe's sphere still shares half the predicted sphere's volume.
#include "bench/scoreboard.hpp"
#include "merge_expect.hpp"
#include "test_util.hpp"

namespace frame {
namespace {

using namespace scoreboard;

// The scoreboard's balm-far group, seed 20261215: its 6th case (seam 140, own B, peer dropped
// to 117 keyframes, nearest 5.07 m).
constexpr uint64_t kSeed = 20261215;
constexpr int kCase = 5;

TEST(MergeConfirm, ALeadIsConfirmedWhereTheRobotsDroveApart) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const auto backend = make_descriptor_backend({});
  const auto [own, peer, truth] = test::balm_split(*backend, BalmKind::Far, kSeed, kCase, "seam 140, own B");

  const MergeConfig config;
  const MergeOutcome m = merge_robot_maps(own, peer, *backend, config);
  const Decision& d = m.decision;
  ASSERT_TRUE(test::right_at_match(m, truth));
  // What carried it: a confirmation, counted, at a site more than r/2 from every own keyframe.
  const auto confirmation = std::find_if(d.supporters.begin(), d.supporters.end(),
                                         [](const Supporter& x) { return x.confirmation && x.independent; });
  ASSERT_NE(confirmation, d.supporters.end()) << describe(d);
  const Eigen::Vector3d site = m.hypotheses[confirmation->hypothesis].own_position;  // the predicted centre
  double nearest = INFINITY;
  for (const KeyframeDescriptor& k : own.keyframes) nearest = std::min(nearest, (k.T_map_sensor.translation() - site).norm());
  EXPECT_GT(nearest, 0.5 * config.sphere.r);
  EXPECT_LE(nearest, 0.695 * config.sphere.r);
}

// A confirmation's own side (Quality::reverse_*) is measured where judge_confirmation()
// reads it (confirmation_reads_own_side()), and only there. The same group's 11th case
// (seam 74, own A, peer dropped to 94 keyframes) has confirmations both ways: one in a
// tunnel fails min_eigenvalue (0.73) and is read from the peer's side, one holds (8.5).
constexpr int kCaseBothSides = 10;

TEST(MergeConfirm, AConfirmationsOwnSideIsMeasuredOnlyWhereItIsRead) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const auto backend = make_descriptor_backend({});
  const auto [own, peer, truth] = test::balm_split(*backend, BalmKind::Far, kSeed, kCaseBothSides, "seam 74, own A");

  const MergeConfig config;
  const MergeOutcome m = merge_robot_maps(own, peer, *backend, config);
  int read = 0, unread = 0;
  for (const Hypothesis& h : m.hypotheses) {
    if (!h.confirmation) continue;
    // The own side's surface: measured exactly where it is read.
    if (confirmation_reads_own_surface(h.quality, config.verify))
      EXPECT_GT(h.quality.reverse_surface_points, 0u) << "own surface read, not measured";
    else
      EXPECT_EQ(h.quality.reverse_surface_points, 0u) << "own surface measured, never read";
    if (confirmation_reads_own_side(h.quality, config.verify)) {
      ++read;
      EXPECT_GT(h.quality.reverse_common_points, 0u) << "own side read, not measured";
    } else {
      ++unread;
      EXPECT_EQ(h.quality.reverse_common_points, 0u) << "own side measured, never read";
    }
  }
  EXPECT_GT(read, 0) << describe(m.decision);
  EXPECT_GT(unread, 0) << describe(m.decision);
}

}  // namespace
}  // namespace frame
