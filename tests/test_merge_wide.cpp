// Wide conditioning in the merge (VerifyConfig::wide_conditioning, Waiver::wide_conditioned),
// on a real balm split of the scoreboard's 16-beam-peer group whose matched places lie in a
// straight stretch of the tunnel: every candidate's 10 m fit fails min_eigenvalue (0.54-0.63
// against 0.9), the right-place ones slid along the axis and turned a degree or two. On the
// 25 m context spheres the right-place fits are conditioned (about 19) and move onto the
// place; the wrong places are not (0.7-2.9).
#include "bench/scoreboard.hpp"
#include "merge_expect.hpp"
#include "test_util.hpp"

namespace frame {
namespace {

using namespace scoreboard;

// The scoreboard's balm-peer16 group, seed 20261215: its 19th case (seam 138, own B).
constexpr uint64_t kSeed = 20261215;
constexpr int kCase = 18;

BalmCase load_split(const DescriptorBackend& backend) {
  return test::balm_split(backend, BalmKind::Peer16, kSeed, kCase, "seam 138, own B");
}

TEST(MergeWide, ATunnelStretchIsConditionedByItsSurroundings) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const auto backend = make_descriptor_backend({});
  const BalmCase sp = load_split(*backend);

  MergeConfig config;
  ASSERT_TRUE(config.verify.wide_conditioning) << "on by default";
  const MergeOutcome m = merge_robot_maps(sp.own, sp.peer, *backend, config);
  const Decision& d = m.decision;
  ASSERT_TRUE(test::right_at_match(m, sp.truth));
  // The accepted fit is a waived one: conditioned on the wide spheres, not on its own.
  const Hypothesis& accepted = m.hypotheses[d.accepted];
  const CheckResult& eig = accepted.verdict[Check::min_eigenvalue];
  EXPECT_FALSE(eig.passed);
  EXPECT_EQ(eig.waiver, Waiver::wide_conditioned) << describe(d);
  EXPECT_EQ(context_status(accepted, config.verify), ContextStatus::passed);
  EXPECT_GE(accepted.context.min_eigenvalue, kContextMinEigenvalue);
  // Every waived fit lies at the place (the wide spheres refuse the tunnel's other stretches).
  for (const Hypothesis& h : m.hypotheses) {
    if (h.verdict[Check::min_eigenvalue].waiver != Waiver::wide_conditioned) continue;
    const Eigen::Vector3d p = h.peer_position;
    EXPECT_LE((sp.truth * p - h.T_own_peer * p).norm(), 0.5) << "candidate " << h.candidate;
  }
}

TEST(MergeWide, WithoutItNoFitOfTheStretchPasses) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const auto backend = make_descriptor_backend({});
  const BalmCase sp = load_split(*backend);

  MergeConfig config;
  config.verify.wide_conditioning = false;
  const MergeOutcome m = merge_robot_maps(sp.own, sp.peer, *backend, config);
  EXPECT_EQ(m.status, MergeStatus::NoOverlap) << describe(m.decision);
  EXPECT_EQ(m.decision.outcome, Outcome::none_passed) << describe(m.decision);
  for (const Hypothesis& h : m.hypotheses) EXPECT_EQ(h.verdict[Check::min_eigenvalue].waiver == Waiver::wide_conditioned, false);
}

// The wide offset search (VerifyConfig::wide_search), on the scoreboard's balm-peer16 group,
// seed 7: its 2nd case (seam 136, own B). Every candidate's 10 m fit slid 3.5-23 m along the
// tunnel (the nearest pair's 3.8 m, failing min_eigenvalue 0.66); the wide fit from the slid
// T12 is not conditioned there. Searched on the context spheres, the nearest pair lands on
// the place.
constexpr uint64_t kSearchSeed = 7;
constexpr int kSearchCase = 1;

TEST(MergeWide, AFitSlidAlongTheTunnelIsSearchedAgainOnItsSurroundings) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const auto backend = make_descriptor_backend({});
  const BalmCase sp = test::balm_split(*backend, BalmKind::Peer16, kSearchSeed, kSearchCase, "seam 136, own B");

  MergeConfig config;
  ASSERT_TRUE(config.verify.wide_search) << "on by default";
  const MergeOutcome m = merge_robot_maps(sp.own, sp.peer, *backend, config);
  const Decision& d = m.decision;
  ASSERT_TRUE(test::right_at_match(m, sp.truth));
  // The accepted fit is the searched one, moved metres along the tunnel onto the place.
  const Hypothesis& accepted = m.hypotheses[d.accepted];
  EXPECT_GE(accepted.wide_search_moved_m, 1.0) << describe(d);
  EXPECT_EQ(accepted.verdict[Check::min_eigenvalue].waiver, Waiver::wide_conditioned);
  EXPECT_TRUE(accepted.look_alike.passed);
  EXPECT_TRUE(accepted.peer_look_alike.applied && accepted.peer_look_alike.passed)
      << "searched only where neither map repeats the place";
  // Every searched fit that passes lies at the place.
  int searched = 0;
  for (const Hypothesis& h : m.hypotheses) {
    if (h.wide_search_moved_m < 0.0 || !h.passes()) continue;
    ++searched;
    const Eigen::Vector3d p = h.peer_position;
    EXPECT_LE((sp.truth * p - h.T_own_peer * p).norm(), 0.5) << "candidate " << h.candidate;
  }
  EXPECT_GE(searched, 1);

  config.verify.wide_search = false;
  const MergeOutcome off = merge_robot_maps(sp.own, sp.peer, *backend, config);
  EXPECT_EQ(off.status, MergeStatus::NoOverlap) << describe(off.decision);
  for (const Hypothesis& h : off.hypotheses) EXPECT_LT(h.wide_search_moved_m, 0.0);
}

}  // namespace
}  // namespace frame
