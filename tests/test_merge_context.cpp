// The context rule in the merge (VerifyConfig::context, Rule::context), on a real balm split
// of the scoreboard's group whose nearest cross-robot keyframes are 4-6 m apart: the right
// place and the same tunnel slid 6.7 m along its axis both pass every check of a 10 m
// sphere, so the rival rule alone refuses (2 vs 1 independent hypotheses). On the 25 m
// spheres the slide matches the walls but not the bends, and is refuted.
#include "bench/scoreboard.hpp"
#include "merge_expect.hpp"
#include "test_util.hpp"

namespace frame {
namespace {

using namespace scoreboard;

// The scoreboard's balm-far group, seed 20261215 (its rng seeded 20261215 + 3, the group's
// index): its 7th case (seam 131, own B, peer dropped to 102 keyframes, nearest 5.63 m).
constexpr uint64_t kSeed = 20261215 + static_cast<int>(BalmKind::Far);
constexpr int kCase = 6;

TEST(MergeContext, ASlideOfTheTunnelIsRefutedByItsSurroundings) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const auto backend = make_descriptor_backend({});
  const BalmData b = load_balm(test::data_path("balm"), *backend);
  const BalmSplit s = nth_balm_split(b, BalmKind::Far, kSeed, kCase);
  ASSERT_EQ(s.label.rfind("seam 131, own B", 0), 0u) << "the split drawn changed: " << s.label;
  const auto [own, peer, truth] = balm_case(b, s);

  MergeConfig config;
  ASSERT_TRUE(config.verify.context) << "on by default";
  // Candidates alone: with predicted confirmations the lead is confirmed (a site 5-7 m from
  // the own keyframes, confirmation_sites()) before the slide is fitted, and the rule that
  // this test is about is never asked (tests/test_merge_confirm.cpp covers that path).
  config.verify.confirmations = 0;
  const MergeOutcome m = merge_robot_maps(own, peer, *backend, config);
  const Decision& d = m.decision;
  ASSERT_TRUE(test::right_at_match(m, truth));
  EXPECT_GE(d.refuted, 1) << describe(d);
  EXPECT_EQ(d.rivals, 0);
  ASSERT_TRUE(d.context_rule.applied);
  EXPECT_TRUE(d.context_rule.passed);
  EXPECT_GT(d.context_rule.value, d.context_rule.limit);
  // The wide fits: the accepted lead's (it refutes) and the refuted rival's, no others.
  int fitted = 0;
  for (const Hypothesis& h : m.hypotheses) fitted += h.context.fitted;
  EXPECT_GE(fitted, 2);
  EXPECT_LT(fitted, static_cast<int>(m.hypotheses.size()));
  EXPECT_TRUE(m.hypotheses[d.accepted].context.fitted);
  EXPECT_GT(m.timing.context_ms, 0.0);
}

// The scoreboard's balm split `index` of group `kind` seeded `seed` (its rng seeded seed + the
// group's index), which must be `label`, merged with the default configuration and, to show
// what the context rule did, with the rule off.
struct ContextCase {
  MergeOutcome on, off;
  Pose truth;
};
ContextCase merge_split(BalmKind kind, uint64_t seed, int index, const std::string& label) {
  const auto backend = make_descriptor_backend({});
  const BalmData b = load_balm(test::data_path("balm"), *backend);
  const BalmSplit s = nth_balm_split(b, kind, seed + static_cast<int>(kind), index);
  EXPECT_EQ(s.label.rfind(label, 0), 0u) << "the split drawn changed: " << s.label;
  const auto [own, peer, truth] = balm_case(b, s);
  MergeConfig off;
  off.verify.context = false;
  return {merge_robot_maps(own, peer, *backend, MergeConfig{}), merge_robot_maps(own, peer, *backend, off), truth};
}

// balm own16, seed 7, seam 94: two agreeing slides of a straight stretch (6.5 m along it,
// conditioned 1.2 and 1.7 on their 10 m spheres) outnumber the right fit, which only its
// 25 m spheres condition (about 24). Their own wide fits are conditioned far less (6.6) and
// explain the surroundings worse: they are refuted before the strongest group is chosen.
TEST(MergeContext, SlidesThatOutnumberTheRightFitAreRefutedByItsSurroundings) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const ContextCase c = merge_split(BalmKind::Own16, 7, 9, "seam 94, own B");
  ASSERT_TRUE(test::right_at_match(c.on, c.truth));
  EXPECT_GE(c.on.decision.refuted, 1) << describe(c.on.decision);
  EXPECT_EQ(c.off.status, MergeStatus::NoOverlap) << describe(c.off.decision);
}

// balm peer16, seed 20261215, seam 39: a rival 2 m / 5 deg off whose wide fit its
// surroundings carried onto the lead's transform (conditioned 23.5 there, the lead 26.3):
// no second place, refuted.
TEST(MergeContext, ARivalItsSurroundingsCarryOntoTheLeadIsRefuted) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const ContextCase c = merge_split(BalmKind::Peer16, 20261215, 5, "seam 39, own B");
  ASSERT_TRUE(test::right_at_match(c.on, c.truth));
  EXPECT_GE(c.on.decision.refuted, 1) << describe(c.on.decision);
  EXPECT_EQ(c.off.status, MergeStatus::NoOverlap) << describe(c.off.decision);
}

}  // namespace
}  // namespace frame
