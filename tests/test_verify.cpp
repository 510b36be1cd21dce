// Verification: thresholds, and agreement between independent candidates. A wrong
// transform published as a merge is the worst failure, so ambiguity means no overlap.
#include "core/candidates/candidates.hpp"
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

TEST(Verify, AgreementOutvotesOneRival) {
  const VerifyConfig c;
  const auto hs = checked({hyp(0, 0, 5.0, 0.7), hyp(1, 30, 5.1, 0.75), hyp(2, 60, 12.0, 0.9)}, c);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.accepted, 1);  // best of the agreeing group
  EXPECT_EQ(d.support, 1);
}

TEST(Verify, SamePlaceDoesNotCountAsIndependentSupport) {
  const VerifyConfig c;
  // Two hits on the same two spheres agreeing, against one rival: 1 vs 1 independent.
  const auto hs = checked({hyp(0, 0, 5.0), hyp(1, 1.0, 5.05), hyp(2, 40, 12.0)}, c);
  EXPECT_EQ(decide(hs, c).accepted, -1);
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
