// Verification: thresholds, and agreement between independent candidates. A wrong
// transform published as a merge is the worst failure, so ambiguity means no overlap.
#include "core/candidates/candidates.hpp"
#include "core/verify/free_space.hpp"
#include "core/verify/overlap.hpp"
#include "core/verify/verify.hpp"
#include "test_util.hpp"

#include <cmath>

namespace frame {
namespace {

Hypothesis hyp(int id, double x_m, double tx, double inliers = 0.8, double eig = 1.0, double rmse = 0.05) {
  Hypothesis h;
  h.candidate = id;
  h.T_own_peer = Pose::Identity();
  h.T_own_peer.translation() = Eigen::Vector3d(tx, 0, 0);
  h.own_position = Eigen::Vector3d(x_m, 0, 0);
  h.peer_position = Eigen::Vector3d(0, x_m, 0);
  h.quality = {rmse * rmse, rmse, inliers, eig};
  return h;
}

std::vector<Hypothesis> checked(std::vector<Hypothesis> hs, const VerifyConfig& c) {
  for (auto& h : hs) check_thresholds(h, c);
  return hs;
}

TEST(Verify, ThresholdsRejectDegenerateAndPoorFits) {
  const VerifyConfig c;
  auto hs = checked({hyp(0, 0, 0, 0.8, 0.001), hyp(1, 0, 0, 0.1), hyp(2, 0, 0, 0.8, 1.0, 1.0)}, c);
  for (const auto& h : hs) EXPECT_FALSE(h.passes);
  EXPECT_NE(hs[0].failed.find("eigenvalue"), std::string::npos);
  EXPECT_NE(hs[1].failed.find("inlier"), std::string::npos);
  EXPECT_NE(hs[2].failed.find("rmse"), std::string::npos);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.accepted, -1);
  EXPECT_NE(d.reason.find("no candidate passed"), std::string::npos);
}

TEST(Verify, LoneCandidateNeedsConfirmation) {
  VerifyConfig c;
  const auto hs = checked({hyp(0, 0, 5.0), hyp(1, 20, 9.0, 0.1)}, c);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.accepted, -1) << "one fit with no independent confirmation is published by default";
  EXPECT_NE(d.reason.find("unconfirmed"), std::string::npos);
  c.min_support = 0;  // thresholds alone
  const Decision alone = decide(hs, c);
  EXPECT_EQ(alone.accepted, 0);
  EXPECT_EQ(alone.support, 0);
}

TEST(Verify, IndependentAgreementIsAccepted) {
  const VerifyConfig c;
  const auto hs = checked({hyp(0, 0, 5.0), hyp(1, 20, 5.1)}, c);
  const Decision d = decide(hs, c);
  EXPECT_GE(d.accepted, 0);
  EXPECT_EQ(d.support, 1);
}

TEST(Verify, DisagreeingIndependentPlacesAreAmbiguous) {
  const VerifyConfig c;
  // Two places of a self-similar tunnel, each fitting well, with different transforms.
  const auto hs = checked({hyp(0, 0, 5.0), hyp(1, 30, 12.0)}, c);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.accepted, -1);
  EXPECT_NE(d.reason.find("ambiguous"), std::string::npos);
}

TEST(Verify, AgreementOutvotesOneRivalOnlyByMoreThanTwice) {
  const VerifyConfig c;
  // Two agreeing places against one: a corridor grid turned by 90 deg did this, so no.
  const auto two = checked({hyp(0, 0, 5.0, 0.7), hyp(1, 30, 5.1, 0.75), hyp(2, 60, 12.0, 0.9)}, c);
  EXPECT_EQ(decide(two, c).accepted, -1);
  const auto three = checked({hyp(0, 0, 5.0, 0.7), hyp(1, 30, 5.1, 0.75), hyp(3, 90, 5.05, 0.72),
                              hyp(2, 60, 12.0, 0.9)}, c);
  const Decision d = decide(three, c);
  EXPECT_EQ(d.accepted, 1);  // best of the agreeing group
  EXPECT_EQ(d.support, 2);
  EXPECT_EQ(d.rivals, 1);
}

TEST(Verify, SamePlaceDoesNotCountAsIndependentSupport) {
  const VerifyConfig c;
  // Two hits on the same two spheres agreeing, against one rival: 1 vs 1 independent.
  const auto hs = checked({hyp(0, 0, 5.0), hyp(1, 1.0, 5.05), hyp(2, 40, 12.0)}, c);
  EXPECT_EQ(decide(hs, c).accepted, -1);
}

// A confirmation is a fit of the lead's T12 on a predicted sphere, new data only.
Hypothesis confirmation_of(const Hypothesis& lead, double x_m, double eig, double inliers = 0.97) {
  Hypothesis c = hyp(lead.candidate, x_m, lead.T_own_peer.translation().x(), inliers, eig);
  c.confirmation = true;
  return c;
}

TEST(Verify, TunnelConfirmationCountsOnlyForAStrongLead) {
  const VerifyConfig c;
  // The lead: a junction, well conditioned, explaining its whole common volume.
  auto strong = checked({hyp(0, 0, 5.0, 0.99, 7.0)}, c)[0];
  // Its confirmation lies along a straight tunnel: low eigenvalue, everything else fine.
  Hypothesis along = confirmation_of(strong, 10, 0.55);
  check_confirmation(along, strong, c);
  EXPECT_TRUE(along.passes) << along.failed;
  const Decision d = decide({strong, along}, c);
  EXPECT_EQ(d.accepted, 0) << "the lead is published, not its confirmation: " << d.reason;
  EXPECT_EQ(d.support, 1);

  // A look-alike junction of smooth corridors: conditioned, but explaining only 85 %.
  auto lookalike = checked({hyp(0, 0, 5.0, 0.85, 6.7)}, c)[0];
  Hypothesis along2 = confirmation_of(lookalike, 10, 0.55);
  check_confirmation(along2, lookalike, c);
  EXPECT_FALSE(along2.passes);
  EXPECT_EQ(decide({lookalike, along2}, c).accepted, -1);

  // A weakly conditioned lead needs a confirmation that is conditioned itself.
  auto weak = checked({hyp(0, 0, 5.0, 0.99, 1.2)}, c)[0];
  Hypothesis along3 = confirmation_of(weak, 10, 0.55), room = confirmation_of(weak, 10, 4.0);
  check_confirmation(along3, weak, c);
  check_confirmation(room, weak, c);
  EXPECT_FALSE(along3.passes);
  EXPECT_TRUE(room.passes) << room.failed;
}

TEST(Verify, ConfirmationsAloneAreNeverPublished) {
  const VerifyConfig c;
  auto lead = checked({hyp(0, 0, 5.0, 0.3)}, c)[0];  // fails: too few inliers
  Hypothesis a = confirmation_of(lead, 10, 4.0), b = confirmation_of(lead, 25, 4.0);
  check_confirmation(a, lead, c);
  check_confirmation(b, lead, c);
  ASSERT_TRUE(a.passes && b.passes);
  const Decision d = decide({lead, a, b}, c);
  EXPECT_EQ(d.accepted, -1) << d.reason;
}

// A robot does not drive through walls: the peer path under T12 must keep clear of own points.
TEST(FreeSpace, PeerPathThroughOwnWallsIsCounted) {
  // Own map: a corridor along x, walls at y = +-1.5 (0.1 m grid), 20 m long.
  VoxelMap own(0.1);
  Cloud walls;
  for (double x = 0; x <= 20.0; x += 0.1)
    for (double z = 0; z <= 2.5; z += 0.1) {
      walls.emplace_back(x, -1.5, z);
      walls.emplace_back(x, 1.5, z);
    }
  own.insert(walls);
  // The peer drove 10 m along its own x axis at 1 m height, keyframes 1 m apart.
  std::vector<Eigen::Vector3d> path;
  for (int k = 0; k <= 10; ++k) path.emplace_back(k, 0, 1.0);
  Pose along = Pose::Identity();
  along.translation() = Eigen::Vector3d(5, 0, 0);
  const PathCheck ok = check_peer_path(own, path, along, 0.2);
  EXPECT_EQ(ok.samples, 101u);
  EXPECT_EQ(ok.collisions, 0u);
  // The same path turned by 90 deg runs across the corridor, through both walls.
  Pose across = Pose::Identity();
  across.linear() = Rz(M_PI / 2);
  across.translation() = Eigen::Vector3d(10, -5, 0);
  const PathCheck bad = check_peer_path(own, path, across, 0.2);
  EXPECT_GE(bad.collisions, 6u);  // 0.1 m samples within 0.2 m: 3 a wall
  EXPECT_LE(bad.collisions, 8u);
  // And verification rejects it.
  Hypothesis h = hyp(0, 0, 0, 0.99, 5.0);
  h.quality.path_samples = bad.samples;
  h.quality.path_collisions = bad.collisions;
  check_thresholds(h, VerifyConfig{});
  EXPECT_FALSE(h.passes);
  EXPECT_NE(h.failed.find("path"), std::string::npos) << h.failed;
  // A gap in the keyframes is not sampled: the robot may have gone round.
  const std::vector<Eigen::Vector3d> gap{{0, 0, 1}, {10, 0, 1}};
  EXPECT_EQ(check_peer_path(own, gap, across, 0.2).samples, 2u);
}

TEST(Overlap, CountsOnlyTheCommonVolume) {
  Cloud own, peer;
  for (int i = -50; i <= 50; ++i)
    for (int j = -50; j <= 50; ++j) own.emplace_back(i * 0.1f, j * 0.1f, 0.0f);
  // The peer sees the same floor plus points far outside the own sphere.
  peer = own;
  for (int i = 0; i < 500; ++i) peer.emplace_back(100.0f + i, 0.0f, 0.0f);
  const OverlapChecker check(own, Eigen::Vector3d::Zero(), 10.0, 0.2);
  const OverlapStats s = check.check(peer, Pose::Identity());
  EXPECT_EQ(s.common, own.size());
  EXPECT_DOUBLE_EQ(s.ratio, 1.0);
  Pose up = Pose::Identity();
  up.translation().z() = 0.5;
  EXPECT_DOUBLE_EQ(check.check(peer, up).ratio, 0.0);
}

// A rough floor: what a look-alike place does not repeat.
float rough(float x, float y) {
  return 0.10f * std::sin(2.1f * x + 0.3f) * std::sin(1.7f * y) + 0.05f * std::sin(3.3f * x + 1.1f * y);
}

TEST(Overlap, SurfaceRmsTellsAPlaceFromItsLookAlike) {
  Cloud own, peer;
  for (int i = -80; i <= 80; ++i)
    for (int j = -80; j <= 80; ++j) {
      const float x = i * 0.1f, y = j * 0.1f;
      own.emplace_back(x, y, rough(x, y));
      // The peer samples the same floor elsewhere on its grid, 5 cm off the own samples.
      peer.emplace_back(x + 0.05f, y + 0.05f, rough(x + 0.05f, y + 0.05f));
    }
  const OverlapChecker check(own, Eigen::Vector3d::Zero(), 6.0, 0.3);
  const OverlapStats right = check.check(peer, Pose::Identity());
  EXPECT_GT(right.ratio, 0.99);
  EXPECT_LT(right.surface_rms_m, 0.01);
  // Slid by 2 m, the floor is still a floor: every point has an own point within 0.3 m,
  // but the bumps no longer match.
  Pose slid = Pose::Identity();
  slid.translation().x() = 2.0;
  const OverlapStats look_alike = check.check(peer, slid);
  EXPECT_GT(look_alike.ratio, 0.95);
  EXPECT_GT(look_alike.surface_rms_m, 0.05) << "the default verify.max_surface_rms_m would not tell them apart";
}

TEST(Verify, ThresholdsRejectAPoorSurfaceFit) {
  const VerifyConfig c;
  std::vector<Hypothesis> hs{hyp(0, 0, 0), hyp(1, 10, 0)};
  hs[0].quality.surface_rms_m = 0.02;
  hs[1].quality.surface_rms_m = 0.09;
  hs = checked(hs, c);
  EXPECT_TRUE(hs[0].passes) << hs[0].failed;
  EXPECT_FALSE(hs[1].passes);
  EXPECT_NE(hs[1].failed.find("surface"), std::string::npos);
}

KeyframeDescriptor kf(int id, double x, std::vector<float> q) {
  KeyframeDescriptor k;
  k.keyframe = id;
  k.T_map_sensor = Pose::Identity();
  k.T_map_sensor.translation().x() = x;
  k.d.q = std::move(q);
  return k;
}

TEST(Candidates, NearestFirstAndSpreadOverPlaces) {
  // Own keyframes 0..9 at x = 0, 1, ..., q = x; the peer has one keyframe with q = 2.2.
  std::vector<KeyframeDescriptor> own, peer{kf(0, 0, {2.2f, 0.0f})};
  for (int i = 0; i < 10; ++i) own.push_back(kf(i, i, {static_cast<float>(i), 0.0f}));
  const PlaceIndex index(own);
  CandidateConfig c;
  c.neighbors_per_query = 5;
  c.min_separation_m = 0.0;
  auto all = find_candidates(index, own, peer, c);
  ASSERT_EQ(all.size(), 5u);
  EXPECT_EQ(all[0].own, 2);
  EXPECT_EQ(all[1].own, 3);
  EXPECT_NEAR(all[0].distance, 0.2f, 1e-5);
  c.min_separation_m = 1.5;  // keyframes 1 m apart (in both maps) are one place
  auto spread = find_candidates(index, own, peer, c);
  EXPECT_LT(spread.size(), all.size());
  for (size_t i = 1; i < spread.size(); ++i) EXPECT_GE(std::abs(spread[i].own - spread[0].own), 2);
}

TEST(PlaceIndexTest, RejectsMismatchedSizes) {
  std::vector<KeyframeDescriptor> own{kf(0, 0, {1, 2}), kf(1, 0, {1, 2, 3})};
  EXPECT_THROW(PlaceIndex{own}, std::invalid_argument);
  std::vector<KeyframeDescriptor> ok{kf(0, 0, {1, 2})};
  const PlaceIndex index(ok);
  EXPECT_THROW(index.knn({1, 2, 3}, 1), std::invalid_argument);
}

}  // namespace
}  // namespace frame
