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

// The scoreboard's balm-far group, seed 20261215: its 7th case (seam 131, own B, peer
// dropped to 102 keyframes, nearest 5.63 m).
constexpr uint64_t kSeed = 20261215;
constexpr int kCase = 6;

TEST(MergeContext, ASlideOfTheTunnelIsRefutedByItsSurroundings) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const auto backend = make_descriptor_backend({});
  const auto [own, peer, truth] = test::balm_split(*backend, BalmKind::Far, kSeed, kCase, "seam 131, own B");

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

// Real splits on which rivals that pass every check of the 10 m spheres outnumber the right
// fit, or stand beside it: the context rule refutes them on the 25 m spheres, so the merge is
// right; with the rule off the same split is "no overlap".
struct RefutedRivals {
  const char* name;  // the rivals: the case's name in the test's name and its failures
  BalmKind kind;
  uint64_t seed;      // bench_scoreboard's
  int index;          // the case's place in the group, from 0
  const char* label;  // what the split drawn must start with
};

const RefutedRivals kRefutedRivals[] = {
    // balm own16, seed 7, seam 94: two agreeing slides of a straight stretch (6.5 m along it,
    // conditioned 1.2 and 1.7 on their 10 m spheres) outnumber the right fit, which only its
    // 25 m spheres condition (about 24). Their own wide fits are conditioned far less (6.6) and
    // explain the surroundings worse: they are refuted before the strongest group is chosen.
    {"SlidesThatOutnumberTheRightFit", BalmKind::Own16, 7, 9, "seam 94, own B"},
    // balm peer16, seed 20261215, seam 39: a rival 2 m / 5 deg off whose wide fit its
    // surroundings carried onto the lead's transform (conditioned 23.5 there, the lead 26.3):
    // no second place, refuted.
    {"ARivalItsSurroundingsCarryOntoTheLead", BalmKind::Peer16, 20261215, 5, "seam 39, own B"},
};

// gtest names a failing case by its parameter: by its name, not its bytes.
void PrintTo(const RefutedRivals& c, std::ostream* os) { *os << c.name; }

class MergeContextRivals : public testing::TestWithParam<RefutedRivals> {};

TEST_P(MergeContextRivals, AreRefutedByTheRightFitsSurroundings) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const RefutedRivals& c = GetParam();
  const auto backend = make_descriptor_backend({});
  const auto [own, peer, truth] = test::balm_split(*backend, c.kind, c.seed, c.index, c.label);
  const MergeOutcome on = merge_robot_maps(own, peer, *backend, MergeConfig{});
  ASSERT_TRUE(test::right_at_match(on, truth)) << c.name;
  EXPECT_GE(on.decision.refuted, 1) << c.name << ": " << describe(on.decision);
  MergeConfig off;
  off.verify.context = false;
  const MergeOutcome without = merge_robot_maps(own, peer, *backend, off);
  EXPECT_EQ(without.status, MergeStatus::NoOverlap) << c.name << ", verify.context off: " << describe(without.decision);
}

INSTANTIATE_TEST_SUITE_P(BalmSplits, MergeContextRivals, testing::ValuesIn(kRefutedRivals),
                         [](const testing::TestParamInfo<RefutedRivals>& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace frame
