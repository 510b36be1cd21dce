// Verification: thresholds, and agreement between independent candidates. A wrong
// transform published as a merge is the worst failure, so ambiguity means no overlap.
#include "core/candidates/candidates.hpp"
#include "core/submap/voxel.hpp"
#include "core/verify/free_space.hpp"
#include "core/verify/overlap.hpp"
#include "core/verify/verify.hpp"
#include "test_util.hpp"

#include <cmath>
#include <limits>
#include <random>

namespace frame {
namespace {

Hypothesis hyp(int id, double x_m, double tx, double inliers = 0.8, double eig = 1.0, double rmse = 0.05) {
  Hypothesis h;
  h.candidate = id;
  h.T_own_peer = Pose::Identity();
  h.T_own_peer.translation() = Eigen::Vector3d(tx, 0, 0);
  h.own_position = Eigen::Vector3d(x_m, 0, 0);
  h.peer_position = Eigen::Vector3d(0, x_m, 0);
  h.quality.fitness = rmse * rmse;
  h.quality.rmse_m = rmse;
  h.quality.common_inlier_ratio = inliers;
  h.quality.min_eigenvalue = eig;
  return h;
}

std::vector<Hypothesis> checked(std::vector<Hypothesis> hs, const VerifyConfig& c) {
  for (auto& h : hs) judge(h, c);
  return hs;
}

// The checks of a verdict that are not ok.
std::vector<Check> failed(const Hypothesis& h) {
  std::vector<Check> out;
  for (const CheckResult& r : h.verdict.checks)
    if (!r.ok()) out.push_back(r.check);
  return out;
}

TEST(Verify, ThresholdsRejectDegenerateAndPoorFits) {
  const VerifyConfig c;
  auto hs = checked({hyp(0, 0, 0, 0.8, 0.001), hyp(1, 0, 0, 0.1), hyp(2, 0, 0, 0.8, 1.0, 1.0)}, c);
  for (const auto& h : hs) EXPECT_FALSE(h.passes());
  EXPECT_EQ(failed(hs[0]), std::vector<Check>{Check::min_eigenvalue});
  EXPECT_EQ(failed(hs[1]), std::vector<Check>{Check::common_inlier_ratio});
  EXPECT_EQ(failed(hs[2]), std::vector<Check>{Check::rmse});
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.accepted, -1);
  EXPECT_EQ(d.outcome, Outcome::none_passed);
  EXPECT_GE(d.closest, 0);
  EXPECT_EQ(d.verdict.failures(), 1);
}

TEST(Verify, VerdictRecordsEveryCheckNotOnlyTheFirstFailure) {
  const VerifyConfig c;
  Hypothesis h = hyp(0, 0, 0, 0.1, 0.2, 0.5);  // poor inliers, degenerate, loose
  h.quality.surface_rms_m = 0.02;
  h.quality.path_collisions = 5;
  judge(h, c);
  EXPECT_EQ(failed(h), (std::vector<Check>{Check::rmse, Check::common_inlier_ratio, Check::path_collisions,
                                           Check::min_eigenvalue}));
  const CheckResult& eig = h.verdict[Check::min_eigenvalue];
  EXPECT_EQ(eig.check, Check::min_eigenvalue);
  EXPECT_DOUBLE_EQ(eig.value, 0.2);
  EXPECT_DOUBLE_EQ(eig.limit, c.min_eigenvalue);
  EXPECT_EQ(eig.bound, Bound::at_least);
  EXPECT_NEAR(eig.margin(), 0.2 - c.min_eigenvalue, 1e-12);
  EXPECT_EQ(eig.waiver, Waiver::none);
  const CheckResult& surface = h.verdict[Check::surface_rms];
  EXPECT_TRUE(surface.passed);
  EXPECT_NEAR(surface.margin(), c.max_surface_rms_m - 0.02, 1e-12);
  EXPECT_DOUBLE_EQ(h.verdict[Check::path_collisions].value, 5.0);
}

TEST(Verify, OneRankingRulePrefersPassingThenExplainedThenTight) {
  const VerifyConfig c;
  auto hs = checked({hyp(0, 0, 0, 0.99, 0.1), hyp(1, 0, 0, 0.6), hyp(2, 0, 0, 0.6, 1.0, 0.2)}, c);
  EXPECT_TRUE(better(hs[1], hs[0], c)) << "a fit that passes beats one that does not, however many inliers";
  EXPECT_TRUE(better(hs[1], hs[2], c)) << "the same inliers, tighter";
  EXPECT_FALSE(better(hs[2], hs[1], c));
  EXPECT_DOUBLE_EQ(fit_score(0.9, 0.0, c.max_rmse_m), 0.9);
  EXPECT_DOUBLE_EQ(fit_score(1.0, c.max_rmse_m, c.max_rmse_m), 0.5);
}

TEST(Verify, LoneCandidateNeedsConfirmation) {
  VerifyConfig c;
  const auto hs = checked({hyp(0, 0, 5.0), hyp(1, 20, 9.0, 0.1)}, c);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.accepted, -1) << "one fit with no independent confirmation is published by default";
  EXPECT_EQ(d.outcome, Outcome::unconfirmed);
  EXPECT_TRUE(d.support_rule.applied);
  EXPECT_FALSE(d.support_rule.passed);
  EXPECT_DOUBLE_EQ(d.support_rule.value, 1.0);
  EXPECT_DOUBLE_EQ(d.support_rule.limit, 2.0);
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
  EXPECT_EQ(d.outcome, Outcome::accepted);
  EXPECT_EQ(d.support, 1);
  ASSERT_EQ(d.supporters.size(), 2u);
  EXPECT_EQ(d.supporters[0].hypothesis, d.accepted) << "the lead comes first";
  EXPECT_TRUE(d.supporters[0].independent && d.supporters[1].independent);
  EXPECT_FALSE(d.supporters[1].confirmation);
  EXPECT_TRUE(d.support_rule.passed);
  EXPECT_DOUBLE_EQ(d.support_rule.margin(), 0.0);
  EXPECT_TRUE(d.rival_rule.passed);
}

TEST(Verify, DisagreeingIndependentPlacesAreAmbiguous) {
  const VerifyConfig c;
  // Two places of a self-similar tunnel, each fitting well, with different transforms.
  const auto hs = checked({hyp(0, 0, 5.0), hyp(1, 30, 12.0)}, c);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.accepted, -1);
  EXPECT_EQ(d.outcome, Outcome::ambiguous);
  EXPECT_EQ(d.groups, 2);
  EXPECT_FALSE(d.rival_rule.passed);
  EXPECT_DOUBLE_EQ(d.rival_rule.limit, kRivalEvidenceFactor * 1.0);
}

TEST(Verify, AgreementOutvotesOneRivalOnlyByMoreThanTwice) {
  const VerifyConfig c;
  // Two agreeing places against one: a corridor grid turned by 90 deg did this, so no.
  const auto two = checked({hyp(0, 0, 5.0, 0.7), hyp(1, 30, 5.1, 0.75), hyp(2, 60, 12.0, 0.9)}, c);
  EXPECT_EQ(decide(two, c).accepted, -1);
  EXPECT_EQ(decide(two, c).outcome, Outcome::ambiguous);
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
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.accepted, -1);
  EXPECT_EQ(d.outcome, Outcome::ambiguous);
  ASSERT_EQ(d.supporters.size(), 2u);
  EXPECT_FALSE(d.supporters[1].independent) << "the same two spheres are no second opinion";
}

// A confirmation is a fit of the lead's T12 on a predicted sphere, new data only; judged
// against its lead (judge_confirmation()).
Hypothesis confirmation_of(const Hypothesis& lead, double x_m, double eig, const VerifyConfig& config,
                           double inliers = 0.97) {
  Hypothesis c = hyp(lead.candidate, x_m, lead.T_own_peer.translation().x(), inliers, eig);
  c.confirmation = true;
  judge_confirmation(c, lead, config);
  return c;
}

// One hypothesis, judged.
Hypothesis judged(Hypothesis h, const VerifyConfig& config) {
  judge(h, config);
  return h;
}

// Two disagreeing groups pass, the rival counted (not discounted): no merge.
void expect_one_counted_rival(const Decision& d) {
  EXPECT_EQ(d.outcome, Outcome::ambiguous) << describe(d);
  EXPECT_EQ(d.accepted, -1);
  EXPECT_EQ(d.rivals, 1);
  EXPECT_EQ(d.discounted, 0);
  EXPECT_TRUE(d.dominance_rule.applied);
  EXPECT_FALSE(d.dominance_rule.passed);
}

// The dominance rule: a fit slid along a tunnel passes min_eigenvalue barely (balm at 16
// beams: 1.0-1.5) where the right fit of the place holds every direction (5-14). Such a
// group is no rival; one conditioned within kRivalDominanceFactor of the best still is.
TEST(Verify, AFarLessConditionedGroupIsNoRival) {
  const VerifyConfig c;
  // The right place twice (independent), the slide once: 2 vs 1 is not more than twice.
  auto hs = checked({hyp(0, 0, 5.0, 0.9, 8.0), hyp(1, 30, 5.1, 0.85, 6.0), hyp(2, 60, 12.0, 0.95, 1.2)}, c);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.outcome, Outcome::accepted) << describe(d);
  EXPECT_EQ(d.accepted, 0);
  EXPECT_EQ(d.rivals, 0);
  EXPECT_EQ(d.discounted, 1);
  EXPECT_EQ(d.groups, 2);
  EXPECT_TRUE(d.dominance_rule.applied);
  EXPECT_TRUE(d.dominance_rule.passed);
  EXPECT_DOUBLE_EQ(d.dominance_rule.value, 8.0);
  EXPECT_DOUBLE_EQ(d.dominance_rule.limit, kRivalDominanceFactor * 1.2);
  EXPECT_TRUE(d.rival_rule.passed);
  // Conditioned within the factor (a look-alike junction holds its directions as well): a rival.
  hs[2].quality.min_eigenvalue = 8.0 / kRivalDominanceFactor + 0.1;
  expect_one_counted_rival(decide(hs, c));
}

// Only a slide is discounted: look-alike junctions of the corridor grid are wrong places
// conditioned every way. Discounting one at 4.2 against another at 22.4 published the
// latter, a 180 deg flip 79 m off (seed 7, case 51700 robot3[0,20) <- robot1[0,20)).
// 22.4 > kRivalDominanceFactor x 4.2: the factor alone would discount the rival.
TEST(Verify, AWellConditionedRivalIsARivalHoweverStrongTheLead) {
  const VerifyConfig c;
  const auto hs = checked({hyp(0, 0, 5.0, 0.8, 22.4), hyp(1, 30, 5.1, 0.89, 7.2), hyp(2, 60, 12.0, 0.78, 4.2)}, c);
  expect_one_counted_rival(decide(hs, c));
}

// A dominated group is no lead either, however many spheres it slid along.
TEST(Verify, AFarLessConditionedGroupIsNoLead) {
  const VerifyConfig c;
  const auto hs = checked({hyp(0, 0, 12.0, 0.99, 1.1), hyp(1, 30, 12.1, 0.99, 1.0), hyp(2, 60, 12.05, 0.99, 1.3),
                           hyp(3, 90, 5.0, 0.8, 7.0), hyp(4, 120, 5.1, 0.8, 6.5)}, c);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.outcome, Outcome::accepted) << describe(d);
  EXPECT_EQ(d.accepted, 3);
  EXPECT_EQ(d.support, 1);
  EXPECT_EQ(d.discounted, 1);
}

// A confirmation that converged away from its lead is evidence against the lead: a group of
// confirmations alone is never discounted.
TEST(Verify, ConfirmationsAgainstTheLeadAreNeverDiscounted) {
  const VerifyConfig c;
  auto hs = checked({hyp(0, 0, 5.0, 0.9, 8.0), hyp(1, 30, 5.1, 0.9, 8.0)}, c);
  Hypothesis away = confirmation_of(hs[0], 60, 1.0, c);
  away.T_own_peer.translation().x() = 12.0;
  ASSERT_TRUE(away.passes());
  hs.push_back(away);
  expect_one_counted_rival(decide(hs, c));
}

TEST(Verify, TunnelConfirmationCountsOnlyForAStrongLead) {
  const VerifyConfig c;
  // The lead: a junction, well conditioned, explaining its whole common volume.
  const Hypothesis strong = judged(hyp(0, 0, 5.0, 0.99, 7.0), c);
  // Its confirmation lies along a straight tunnel: low eigenvalue, everything else fine.
  const Hypothesis along = confirmation_of(strong, 10, 0.55, c);
  EXPECT_TRUE(along.passes()) << describe(decide({along}, c));
  EXPECT_FALSE(along.verdict[Check::min_eigenvalue].passed) << "the failure is recorded";
  EXPECT_EQ(along.verdict[Check::min_eigenvalue].waiver, Waiver::strong_lead) << "and waived, with why";
  const Decision d = decide({strong, along}, c);
  EXPECT_EQ(d.accepted, 0) << "the lead is published, not its confirmation: " << describe(d);
  EXPECT_EQ(d.support, 1);
  ASSERT_EQ(d.supporters.size(), 2u);
  EXPECT_FALSE(d.supporters[0].confirmation);
  EXPECT_TRUE(d.supporters[1].confirmation) << "the decision marks which supporters were confirmations";

  // A look-alike junction of smooth corridors: conditioned, but explaining only 85 %.
  const Hypothesis lookalike = judged(hyp(0, 0, 5.0, 0.85, 6.7), c);
  const Hypothesis along2 = confirmation_of(lookalike, 10, 0.55, c);
  EXPECT_FALSE(along2.passes());
  EXPECT_EQ(along2.verdict[Check::min_eigenvalue].waiver, Waiver::none);
  EXPECT_EQ(decide({lookalike, along2}, c).accepted, -1);

  // A weakly conditioned lead needs a confirmation that is conditioned itself.
  const Hypothesis weak = judged(hyp(0, 0, 5.0, 0.99, 1.2), c);
  const Hypothesis along3 = confirmation_of(weak, 10, 0.55, c), room = confirmation_of(weak, 10, 4.0, c);
  EXPECT_FALSE(along3.passes());
  EXPECT_TRUE(room.passes());
  EXPECT_EQ(room.verdict[Check::min_eigenvalue].waiver, Waiver::none) << "nothing waived that passed";
}

// The corridor grid (seed 7, run 51700, robot2[0,20) <- robot3[0,20)) published a 180 deg
// flip 40 m off: a junction lead (eigenvalue 22, inlier ratio 0.95, RMSE 0.25 m) and one
// tunnel confirmation, its eigenvalue waived. In a lattice a tunnel continues every
// look-alike junction: only a lead that fits its sphere tightly may carry one.
TEST(Verify, ALatticeLookAlikeLeadIsNoStrongLead) {
  const VerifyConfig c;
  const Hypothesis look_alike = judged(hyp(0, 0, 5.0, 0.95, 22.0, 0.252), c);
  ASSERT_TRUE(look_alike.passes()) << "the lead itself passes every check";
  EXPECT_GE(look_alike.quality.common_inlier_ratio, c.confirm_lead_inlier_ratio) << "conditioned and explaining 95 %";
  EXPECT_GE(look_alike.quality.min_eigenvalue, c.confirm_lead_eigenvalue);
  EXPECT_FALSE(strong_lead(look_alike, c)) << "but not tightly";
  const Hypothesis along = confirmation_of(look_alike, 10, 0.58, c, 1.0);
  EXPECT_FALSE(along.passes());
  EXPECT_EQ(along.verdict[Check::min_eigenvalue].waiver, Waiver::none);
  const Decision d = decide({look_alike, along}, c);
  EXPECT_EQ(d.outcome, Outcome::unconfirmed) << describe(d);
  EXPECT_TRUE(d.strong_lead.applied);
  EXPECT_FALSE(d.strong_lead.passed);
  EXPECT_NEAR(d.strong_lead.value, fit_score(0.95, 0.252, c.max_rmse_m), 1e-12);
  EXPECT_DOUBLE_EQ(d.strong_lead.limit, c.confirm_lead_fit_score);
  // The right lead of balm with a 16-beam peer (seed 7): 0.99 of its volume at RMSE 0.218 m.
  const Hypothesis balm = judged(hyp(0, 0, 5.0, 0.99, 6.69, 0.218), c);
  EXPECT_TRUE(strong_lead(balm, c));
  const Decision ok = decide({balm, confirmation_of(balm, 10, 0.62, c, 1.0)}, c);
  EXPECT_EQ(ok.outcome, Outcome::accepted) << describe(ok);
  EXPECT_TRUE(ok.strong_lead.applied && ok.strong_lead.passed);
  EXPECT_FALSE(decide({balm, judged(hyp(1, 30, 5.0), c)}, c).strong_lead.applied) << "no tunnel confirmation, no rule";
}

// The strong-lead rule needs three limits; its record is the one that decided, so that a
// refusal never shows a value inside its limit (a lead explaining 90 % with a fit score of
// 0.83 was recorded as fit score 0.83 >= 0.66, failed).
TEST(Verify, StrongLeadRuleRecordsTheLimitThatFailed) {
  const VerifyConfig c;
  auto expect_refused_by = [&](const Hypothesis& lead, Rule rule, double value, double limit) {
    const Decision d = decide({lead, confirmation_of(lead, 10, 0.55, c, 1.0)}, c);
    EXPECT_EQ(d.outcome, Outcome::unconfirmed) << describe(d);
    ASSERT_TRUE(d.strong_lead.applied);
    EXPECT_FALSE(d.strong_lead.passed);
    EXPECT_EQ(d.strong_lead.rule, rule) << to_string(d.strong_lead.rule);
    EXPECT_DOUBLE_EQ(d.strong_lead.value, value);
    EXPECT_DOUBLE_EQ(d.strong_lead.limit, limit);
    EXPECT_LT(d.strong_lead.margin(), 0.0) << "a failed rule shows its value outside its limit";
  };
  const Hypothesis sparse = judged(hyp(0, 0, 5.0, 0.85, 7.0, 0.05), c);
  ASSERT_GE(fit_score(0.85, 0.05, c.max_rmse_m), c.confirm_lead_fit_score) << "the fit score alone would pass";
  expect_refused_by(sparse, Rule::strong_lead_inlier_ratio, 0.85, c.confirm_lead_inlier_ratio);
  const Hypothesis slide = judged(hyp(0, 0, 5.0, 0.99, 2.0, 0.05), c);
  expect_refused_by(slide, Rule::strong_lead_eigenvalue, 2.0, c.confirm_lead_eigenvalue);
  const Hypothesis loose = judged(hyp(0, 0, 5.0, 0.95, 22.0, 0.252), c);
  expect_refused_by(loose, Rule::strong_lead, fit_score(0.95, 0.252, c.max_rmse_m), c.confirm_lead_fit_score);
  // Every limit met: the record is the fit score's, passed.
  const Hypothesis strong = judged(hyp(0, 0, 5.0, 0.99, 7.0, 0.05), c);
  const RuleResult r = strong_lead_rule(strong, c);
  EXPECT_TRUE(r.passed && r.applied);
  EXPECT_EQ(r.rule, Rule::strong_lead);
  EXPECT_DOUBLE_EQ(r.limit, c.confirm_lead_fit_score);
  EXPECT_GE(r.margin(), 0.0);
}

// Per-inlier information of a fit (Quality::information) that holds x, y and z this well.
Eigen::Matrix3d information(double x, double y, double z) { return Eigen::Vector3d(x, y, z).asDiagonal(); }

// A lead whose common volume was also counted from the own side (Quality::reverse_*).
Hypothesis with_own_side(Hypothesis h, size_t peer_points, size_t own_points, double own_ratio, double own_rmse) {
  h.quality.common_points = peer_points;
  h.quality.reverse_common_points = own_points;
  h.quality.reverse_inlier_ratio = own_ratio;
  h.quality.reverse_rmse_m = own_rmse;
  return h;
}

// balm, own side thinned to 16 beams (seed 20261215, seam 124): the right lead explains 77 %
// of its common volume at RMSE 0.30 m, because the 64-beam peer's points between the own
// rings have no own point within inlier_m; counted from the own side (8040 own points
// against 11505 peer points there) 95 % at 0.164 m. Its tunnel confirmation fails only
// min_eigenvalue (0.61, along the tunnel's axis, which the lead holds at 6.8).
TEST(Verify, ASparseOwnMapsRightLeadIsJudgedFromItsOwnSide) {
  const VerifyConfig c;
  Hypothesis lead = with_own_side(hyp(0, 0, 5.0, 0.77, 6.82, 0.298), 11505, 8040, 0.948, 0.164);
  lead.quality.information = information(6.82, 40.0, 60.0);
  lead = judged(lead, c);
  ASSERT_TRUE(lead.passes());
  EXPECT_FALSE(strong_lead(lead, c)) << "from the peer side, the sparse own map hides how well it fits";
  const SideFit side = sparse_side(lead.quality);
  EXPECT_TRUE(side.own_side);
  EXPECT_DOUBLE_EQ(side.inlier_ratio, 0.948);
  Hypothesis along = hyp(0, 10, 5.0, 0.97, 0.61);
  along.quality.information = information(0.61, 35.0, 50.0);  // free along x, the tunnel's axis
  along.confirmation = true;
  judge_confirmation(along, lead, c);
  EXPECT_EQ(along.verdict[Check::min_eigenvalue].waiver, Waiver::strong_lead);
  const Decision d = decide({lead, along}, c);
  EXPECT_EQ(d.outcome, Outcome::accepted) << describe(d);
  ASSERT_TRUE(d.strong_lead.applied);
  EXPECT_TRUE(d.strong_lead.passed);
  EXPECT_EQ(d.strong_lead.rule, Rule::strong_lead);
  EXPECT_NEAR(d.strong_lead.value, fit_score(0.948, 0.164, c.max_rmse_m), 1e-12);

  // The same figures, but both sides equally dense: no reason to read the own side.
  const Hypothesis dense = judged(with_own_side(hyp(0, 0, 5.0, 0.77, 6.82, 0.298), 8040, 11505, 0.948, 0.164), c);
  EXPECT_FALSE(sparse_side(dense.quality).own_side);
  EXPECT_FALSE(strong_lead(dense, c));
}

// A fit slid along a tunnel looks perfect from a sparse own side (balm own16 seed 7: own
// points 0.98-0.99 within inlier_m of the peer's, at 0.11-0.13 m) and is weak along the
// tunnel's axis (1.2-2.4; a wrong lead of seed 20261215, 18 m off: 1.59 along its
// confirmation's axis). A confirmation in the same tunnel leaves that axis to it: refused.
// In a tunnel of another direction the confirmation holds the slide's axis itself, and the
// lead need only hold the one the confirmation leaves free.
TEST(Verify, ALeadSlidAlongTheConfirmationsTunnelIsNoStrongLead) {
  const VerifyConfig c;
  Hypothesis slide = with_own_side(hyp(0, 0, 5.0, 0.66, 1.59, 0.25), 6800, 4200, 0.99, 0.116);
  slide.quality.information = information(1.59, 30.0, 45.0);
  slide = judged(slide, c);
  ASSERT_TRUE(slide.passes());
  Hypothesis same_tunnel = hyp(0, 10, 5.0, 0.97, 0.55);
  same_tunnel.quality.information = information(0.55, 25.0, 40.0);
  same_tunnel.confirmation = true;
  judge_confirmation(same_tunnel, slide, c);
  EXPECT_EQ(same_tunnel.verdict[Check::min_eigenvalue].waiver, Waiver::none);
  const Decision d = decide({slide, same_tunnel}, c);
  EXPECT_EQ(d.outcome, Outcome::unconfirmed) << describe(d);
  EXPECT_EQ(d.strong_lead.rule, Rule::strong_lead_eigenvalue);
  EXPECT_NEAR(d.strong_lead.value, 1.59, 1e-12);
  EXPECT_LT(d.strong_lead.margin(), 0.0);
  // A tunnel along y: the lead holds y at 30, the confirmation holds x.
  Hypothesis crossing = hyp(0, 10, 5.0, 0.97, 0.55);
  crossing.quality.information = information(25.0, 0.55, 40.0);
  crossing.confirmation = true;
  judge_confirmation(crossing, slide, c);
  EXPECT_EQ(crossing.verdict[Check::min_eigenvalue].waiver, Waiver::strong_lead);
  EXPECT_NEAR(axis_information(slide.quality, crossing.quality), 30.0, 1e-9);
  // Unmeasured information (either side): the lead's own weakest direction, as before.
  EXPECT_DOUBLE_EQ(axis_information(slide.quality, hyp(0, 10, 5.0).quality), 1.59);
}

// balm, own side thinned to 16 beams (seed 20261215, seam 138): the right lead's confirmation
// (0.11 m from the truth) explains 40 % of its common volume at RMSE 0.367 m from the
// 64-beam peer's side, whose points between the own rings have no own point within
// inlier_m; from the own side (3069 own points against 8570 peer points there) 92 % at
// 0.165 m. Its spheres are concentric, so the sparser side is the sparser sensor's.
TEST(Verify, ASparseOwnMapsConfirmationIsJudgedFromItsOwnSide) {
  VerifyConfig c;
  c.confirm_sparse_side = true;
  const Hypothesis lead = judged(with_own_side(hyp(0, 0, 5.0, 0.73, 8.7, 0.26), 9000, 5700, 0.95, 0.166), c);
  ASSERT_TRUE(lead.passes());
  auto confirmation = [&](size_t peer_points, size_t own_points, double own_ratio, double own_rmse) {
    Hypothesis h = with_own_side(hyp(0, 10, 5.0, 0.40, 2.85, 0.367), peer_points, own_points, own_ratio, own_rmse);
    h.confirmation = true;
    judge_confirmation(h, lead, c);
    return h;
  };
  const Hypothesis right = confirmation(8570, 3069, 0.92, 0.165);
  EXPECT_TRUE(right.passes()) << "from the own side every check passes";
  EXPECT_DOUBLE_EQ(right.verdict[Check::rmse].value, 0.165);
  EXPECT_DOUBLE_EQ(right.verdict[Check::common_inlier_ratio].value, 0.92);
  const Decision d = decide({lead, right}, c);
  EXPECT_EQ(d.outcome, Outcome::accepted) << describe(d);

  // Its own points explained no better than the peer's: still refused on both checks.
  const Hypothesis poor = confirmation(8570, 3069, 0.40, 0.367);
  EXPECT_EQ(failed(poor), (std::vector<Check>{Check::rmse, Check::common_inlier_ratio}));
  // The own side the denser one: the peer's figures stand.
  const Hypothesis dense_own = confirmation(3069, 8570, 0.92, 0.165);
  EXPECT_EQ(failed(dense_own), (std::vector<Check>{Check::rmse, Check::common_inlier_ratio}));
  // A tunnel confirmation (min_eigenvalue failed, waived for this strong lead) stays on the
  // peer's figures: the corridor grid's 180 deg flip was confirmed by one whose 329 own
  // points fitted it at 0.10 m, 1431 peer points at 0.357 m.
  Hypothesis tunnel = with_own_side(hyp(0, 10, 5.0, 0.40, 0.64, 0.367), 8570, 3069, 0.92, 0.165);
  tunnel.confirmation = true;
  judge_confirmation(tunnel, lead, c);
  EXPECT_EQ(tunnel.verdict[Check::min_eigenvalue].waiver, Waiver::strong_lead);
  EXPECT_EQ(failed(tunnel), (std::vector<Check>{Check::rmse, Check::common_inlier_ratio}));
  // Off: the peer's figures stand, the lead stays unconfirmed.
  c.confirm_sparse_side = false;
  const Hypothesis off = confirmation(8570, 3069, 0.92, 0.165);
  EXPECT_EQ(failed(off), (std::vector<Check>{Check::rmse, Check::common_inlier_ratio}));
  EXPECT_EQ(decide({lead, off}, c).outcome, Outcome::unconfirmed);
}

// balm, own side thinned to 16 beams (seed 7, seam 128): a right confirmation 0.06 m from
// the truth fails only the surface check from the peer side (0.065 m against 0.050): the
// 16-beam own planes it is measured against are fitted across rings. Its own points lie
// 0.027 m from the 64-beam peer's planes, and 98 % of them have a peer point near. Two
// confirmations of a fit slid 6.5 m along the same tunnel (seam 96) fit the peer's planes
// from the own side as well (0.051-0.052 m, under their limits of 0.056-0.059 m): one
// explains only 74 % of its own points, the other holds 1.72 along its weakest axis, a
// slide's. Both keep the peer's surface figure, and fail it.
TEST(Verify, ASparseOwnMapsConfirmationReadsItsSurfaceFromItsOwnSide) {
  VerifyConfig c;
  const Hypothesis lead = judged(with_own_side(hyp(0, 0, 5.0, 0.73, 8.7, 0.26), 9000, 5700, 0.95, 0.166), c);
  ASSERT_TRUE(lead.passes());
  struct Figures {
    size_t peer_points, own_points;
    double own_ratio, own_rmse, eig, surf, noise, peer_noise, own_surf;
    size_t own_surf_points;
  };
  auto confirmation = [&](const Figures& f) {
    Hypothesis h = with_own_side(hyp(0, 10, 5.0, 0.45, f.eig, 0.383), f.peer_points, f.own_points, f.own_ratio,
                                 f.own_rmse);
    h.quality.surface_rms_m = f.surf;
    h.quality.surface_noise_m = f.noise;
    h.quality.peer_noise_m = f.peer_noise;
    h.quality.reverse_surface_rms_m = f.own_surf;
    h.quality.reverse_surface_points = f.own_surf_points;
    h.confirmation = true;
    judge_confirmation(h, lead, c);
    return h;
  };
  const Figures right{9310, 3115, 0.98, 0.120, 4.75, 0.065, 0.026, 0.029, 0.027, 1753};
  ASSERT_TRUE(confirmation_reads_own_surface(confirmation(right).quality, c));
  EXPECT_TRUE(confirmation(right).passes()) << "from the own side every check passes";
  EXPECT_DOUBLE_EQ(confirmation(right).verdict[Check::surface_rms].value, 0.027);
  EXPECT_EQ(decide({lead, confirmation(right)}, c).outcome, Outcome::accepted);

  // The own side's surface not measured: the peer's figure stands.
  Figures unmeasured = right;
  unmeasured.own_surf = 0.0, unmeasured.own_surf_points = 0;
  EXPECT_EQ(failed(confirmation(unmeasured)), std::vector<Check>{Check::surface_rms});
  // The own side the denser one: the peer's figures stand, its surface too.
  Figures dense_own = right;
  std::swap(dense_own.peer_points, dense_own.own_points);
  EXPECT_FALSE(confirmation_reads_own_surface(confirmation(dense_own).quality, c));
  EXPECT_EQ(failed(confirmation(dense_own)), (std::vector<Check>{Check::rmse, Check::surface_rms}));
  // Slid along the tunnel, its own points explained at 74 %: the peer's surface figure.
  const Figures slid{12749, 8945, 0.74, 0.246, 6.19, 0.068, 0.031, 0.037, 0.052, 4253};
  EXPECT_FALSE(confirmation_reads_own_surface(confirmation(slid).quality, c));
  EXPECT_EQ(failed(confirmation(slid)), std::vector<Check>{Check::surface_rms});
  EXPECT_EQ(decide({lead, confirmation(slid)}, c).outcome, Outcome::unconfirmed);
  // Slid, its own points explained at 93 %, but weak along its axis as a slide is.
  const Figures slide{12298, 5366, 0.93, 0.198, 1.72, 0.070, 0.033, 0.035, 0.051, 3054};
  ASSERT_LE(slide.eig, kSlideEigenvalue);
  EXPECT_FALSE(confirmation_reads_own_surface(confirmation(slide).quality, c));
  EXPECT_EQ(failed(confirmation(slide)), std::vector<Check>{Check::surface_rms});
  // Off (confirm_sparse_side): the peer's figures, the surface too.
  c.confirm_sparse_side = false;
  EXPECT_FALSE(confirmation_reads_own_surface(confirmation(right).quality, c));
  EXPECT_EQ(failed(confirmation(right)), (std::vector<Check>{Check::rmse, Check::surface_rms}));
}

TEST(Overlap, ReverseOverlapCountsFromTheOwnSide) {
  // A dense peer floor (0.1 m) and a sparse own one: rows 1.6 m apart, as rings far out are.
  Cloud own, peer;
  for (int i = -60; i <= 60; ++i)
    for (int j = -60; j <= 60; ++j) {
      peer.emplace_back(i * 0.1f, j * 0.1f, 0.0f);
      if (j % 16 == 0) own.emplace_back(i * 0.1f, j * 0.1f, 0.0f);
    }
  const OverlapStats forward = OverlapChecker(own, Eigen::Vector3d::Zero(), 5.0, 0.3).check(peer, Pose::Identity());
  EXPECT_LT(forward.ratio, 0.6) << "peer points between the rows have no own point within 0.3 m";
  const ReverseOverlap rev = reverse_overlap(own, peer, Pose::Identity(), Eigen::Vector3d::Zero(), 5.0, 0.3, 1.0);
  EXPECT_LT(rev.common, forward.common);
  EXPECT_DOUBLE_EQ(rev.ratio, 1.0);
  EXPECT_LT(rev.rmse_m, 1e-6);
  // Lifted 0.5 m, no own point has a peer point within 0.3 m; within 1 m, all at 0.5 m.
  Pose up = Pose::Identity();
  up.translation().z() = 0.5;
  const ReverseOverlap lifted = reverse_overlap(own, peer, up, Eigen::Vector3d::Zero(), 5.0, 0.3, 1.0);
  EXPECT_DOUBLE_EQ(lifted.ratio, 0.0);
  EXPECT_NEAR(lifted.rmse_m, 0.5, 1e-5);
  // Only own points inside the peer sphere count: its centre moved 4 m, a lens is left.
  const ReverseOverlap lens = reverse_overlap(own, peer, Pose::Identity(), Eigen::Vector3d(4.0, 0, 0), 5.0, 0.3, 1.0);
  EXPECT_GT(lens.common, 0u);
  EXPECT_LT(lens.common, rev.common);
}

TEST(Verify, ConfirmationsAloneAreNeverPublished) {
  const VerifyConfig c;
  const Hypothesis lead = judged(hyp(0, 0, 5.0, 0.3), c);  // fails: too few inliers
  const Hypothesis a = confirmation_of(lead, 10, 4.0, c), b = confirmation_of(lead, 25, 4.0, c);
  ASSERT_TRUE(a.passes() && b.passes());
  const Decision d = decide({lead, a, b}, c);
  EXPECT_EQ(d.accepted, -1) << describe(d);
  EXPECT_EQ(d.outcome, Outcome::only_confirmations);
}

TEST(Verify, LookAlikeGateIsARuleWithValueAndLimit) {
  const VerifyConfig c;
  const RuleResult near = look_alike_gate(0.2, c), far = look_alike_gate(0.8, c);
  EXPECT_EQ(near.rule, Rule::look_alike);
  EXPECT_TRUE(near.applied);
  EXPECT_FALSE(near.passed);
  EXPECT_DOUBLE_EQ(near.limit, c.confirm_min_look_alike_q);
  EXPECT_TRUE(far.passed);
  EXPECT_TRUE(look_alike_gate(std::numeric_limits<double>::infinity(), c).passed) << "no look-alike at all";
  // The decision carries its lead's gate.
  auto hs = checked({hyp(0, 0, 5.0), hyp(1, 20, 5.1)}, c);
  hs[0].look_alike = far;
  hs[1].look_alike = far;
  EXPECT_TRUE(decide(hs, c).look_alike.applied);
}

// The corridor grid (seed 72500, robot3 <- robot1[0,20)) published a 180 deg flip 171 m
// off: peer keyframes 1 and 2 fitted to own keyframes 26 and 31, whose own place repeats
// along the lattice. One stretch of the peer map fitted to two own look-alikes is one opinion.
TEST(Verify, OnePeerStretchOnTwoOwnLookAlikesIsOneOpinion) {
  VerifyConfig c;
  c.look_alike_independence = true;
  auto hs = checked({hyp(0, 0, 5.0), hyp(1, 0, 5.05)}, c);
  hs[1].own_position.x() = 8.0;         // another own sphere, 8 m away
  hs[1].peer_position.y() = 1.0;        // the peer's next keyframe, 1 m on
  const Decision plain = decide(hs, c);
  EXPECT_EQ(plain.outcome, Outcome::accepted) << "own spheres 8 m apart: two opinions when the place is unique";
  EXPECT_EQ(plain.independence, Independence::either_map);
  for (auto& h : hs) h.look_alike = look_alike_gate(0.2, c);  // the own map repeats the place
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.outcome, Outcome::unconfirmed) << describe(d);
  EXPECT_EQ(d.accepted, -1);
  EXPECT_EQ(d.independence, Independence::peer_map);
  ASSERT_EQ(d.supporters.size(), 2u);
  EXPECT_FALSE(d.supporters[1].independent);
  // Peer keyframes 8 m apart still share most of their spheres (the self-similar
  // corridors' 180 deg flip, case 82507); a second stretch look_alike_independent_m away is
  // a second opinion again.
  hs[1].peer_position.y() = 8.0;
  EXPECT_EQ(decide(hs, c).outcome, Outcome::unconfirmed);
  hs[1].peer_position.y() = 0.5 + c.look_alike_independent_m;
  EXPECT_EQ(decide(hs, c).outcome, Outcome::accepted);
  hs[1].peer_position.y() = 1.0;
  c.look_alike_independence = false;  // the default: own spheres apart count again
  EXPECT_EQ(decide(hs, c).outcome, Outcome::accepted);
}

// The self-similar corridors (seed 82507, both ways) published a 180 deg flip 26 m and 90 m
// off: own 35 / peer 10 and own 43 / peer 2, own look-alike q 0.07 and 0.32, and the peer's
// places repeat in the peer's map as well (0.10, 0.32). Where both maps repeat the place
// (VerifyConfig::peer_look_alike_independence), one peer stretch on two own spheres is one opinion,
// without the own-map rule (look_alike_independence) that the mine's right merges fail.
TEST(Verify, APlaceRepeatingInBothMapsCountsPeerSitesApart) {
  VerifyConfig c;
  auto hs = checked({hyp(0, 0, 5.0), hyp(1, 0, 5.05)}, c);
  hs[1].own_position.x() = 8.0;         // another own sphere, 8 m away
  hs[1].peer_position.y() = 8.0;        // the peer 8 m on: its spheres share most of their volume
  for (auto& h : hs) {
    h.look_alike = look_alike_gate(0.2, c);
    h.peer_look_alike = look_alike_gate(0.2, c, Rule::peer_look_alike);
  }
  EXPECT_EQ(hs[0].peer_look_alike.rule, Rule::peer_look_alike);
  EXPECT_FALSE(hs[0].peer_look_alike.passed);
  ASSERT_FALSE(c.peer_look_alike_independence) << "off by default";
  EXPECT_EQ(decide(hs, c).outcome, Outcome::accepted) << "off: either map, as before";
  c.peer_look_alike = true;
  EXPECT_EQ(decide(hs, c).outcome, Outcome::accepted) << "the peer gate alone does not change the count";
  c.peer_look_alike = false;
  c.peer_look_alike_independence = true;
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.outcome, Outcome::unconfirmed) << describe(d);
  EXPECT_EQ(d.independence, Independence::peer_map);
  EXPECT_TRUE(d.peer_look_alike.applied);
  EXPECT_FALSE(d.peer_look_alike.passed);
  // The peer map alone repeating the place is not enough to count its sites only ...
  for (auto& h : hs) h.look_alike = look_alike_gate(0.8, c);
  EXPECT_EQ(decide(hs, c).outcome, Outcome::accepted);
  EXPECT_EQ(decide(hs, c).independence, Independence::either_map);
  // ... nor the own map alone (the mine: a peer stretch on two own look-alikes, right).
  for (auto& h : hs) {
    h.look_alike = look_alike_gate(0.2, c);
    h.peer_look_alike = look_alike_gate(0.8, c, Rule::peer_look_alike);
  }
  EXPECT_EQ(decide(hs, c).outcome, Outcome::accepted);
  // An own map too small to hold any keyframe more than r away says nothing (the corridor
  // grid, seed 51700, robot2[0,20) <- robot1[0,20): a 34 m shift on own keyframes 12 and 7,
  // peer keyframes 3 and 2): the peer's map then tells alone.
  for (auto& h : hs) {
    h.look_alike = look_alike_gate(std::numeric_limits<double>::infinity(), c);
    h.peer_look_alike = look_alike_gate(0.2, c, Rule::peer_look_alike);
  }
  EXPECT_EQ(decide(hs, c).outcome, Outcome::unconfirmed);
  // A second stretch look_alike_independent_m away is a second opinion again.
  hs[1].peer_position.y() = 0.5 + c.look_alike_independent_m;
  EXPECT_EQ(decide(hs, c).outcome, Outcome::accepted);
}

// Whether a place repeats, as the gates applied to it say: the own gate always, the peer's
// only with VerifyConfig::peer_look_alike; a gate not applied says nothing.
TEST(Verify, APlaceRepeatsWhenEitherAppliedGateFails) {
  VerifyConfig c;
  Hypothesis h = hyp(0, 0, 5.0);
  EXPECT_FALSE(place_repeats(h, c));
  h.peer_look_alike = look_alike_gate(0.2, c, Rule::peer_look_alike);
  EXPECT_FALSE(place_repeats(h, c)) << "off: the peer's gate is not read";
  c.peer_look_alike = true;
  EXPECT_TRUE(place_repeats(h, c));
  h.peer_look_alike = look_alike_gate(0.8, c, Rule::peer_look_alike);
  EXPECT_FALSE(place_repeats(h, c));
  h.look_alike = look_alike_gate(0.2, c);
  EXPECT_TRUE(place_repeats(h, c));
  // The peer's gate standing in only for an own map too small to tell (gate value infinity).
  c.peer_look_alike = false;
  c.peer_look_alike_silent_own = true;
  h.look_alike = look_alike_gate(0.8, c);
  h.peer_look_alike = look_alike_gate(0.2, c, Rule::peer_look_alike);
  EXPECT_FALSE(place_repeats(h, c)) << "the own map shows no look-alike: it tells";
  h.look_alike = look_alike_gate(std::numeric_limits<double>::infinity(), c);
  EXPECT_TRUE(place_repeats(h, c)) << "the own map is silent: the peer's tells";
  c.peer_look_alike_silent_own = false;
  EXPECT_FALSE(place_repeats(h, c));
}

// A rival is counted the loose way: a stricter count of the winner's group never makes
// the rival look weaker than it is.
TEST(Verify, RivalsAreCountedInEitherMap) {
  VerifyConfig c;
  c.look_alike_independence = true;
  auto hs = checked({hyp(0, 0, 5.0, 0.9), hyp(1, 30, 5.05, 0.9), hyp(2, 60, 5.1, 0.9), hyp(3, 90, 12.0, 0.5),
                     hyp(4, 90, 12.05, 0.5)}, c);
  hs[4].own_position.x() = 100.0;        // the rival: one peer stretch, two own spheres
  for (auto& h : hs) h.look_alike = look_alike_gate(0.2, c);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.rivals, 2) << describe(d);
  EXPECT_EQ(d.outcome, Outcome::ambiguous) << "3 vs 2 is not more than twice";
}

// The context rule is off by default (VerifyConfig::context); these tests turn it on.
VerifyConfig context_on() {
  VerifyConfig c;
  c.context = true;
  return c;
}

// The context fit of h (core/verify/context.hpp), as the merge loop records it: fitted from
// h's T12 on the wide spheres, which moved it by moved_m along x and conditioned it so.
void fit_context(Hypothesis& h, double wide_eigenvalue, double moved_m = 0.0) {
  h.context.asked = h.context.fitted = true;
  h.context.T_own_peer = h.T_own_peer;
  h.context.T_own_peer.translation().x() += moved_m;
  h.context.moved_m = moved_m;
  h.context.min_eigenvalue = wide_eigenvalue;
  // As a right balm lead's wide fit reads (the data figures explains_worse() compares).
  h.context.common_inlier_ratio = 0.8;
  h.context.surface_rms_m = 0.08;
}

// h as the merge loop leaves a fit that failed only min_eigenvalue at a place whose own map
// shows no look-alike (the nearest at `look_alike`, in q distance): carried to its wide
// spheres, which conditioned it `wide_eigenvalue`, and judged.
Hypothesis widened(Hypothesis h, double wide_eigenvalue, const VerifyConfig& c, double look_alike = 0.8) {
  h.look_alike = look_alike_gate(look_alike, c);
  fit_context(h, wide_eigenvalue);
  judge(h, c);
  return h;
}

// A rival's wide fit that explains the surroundings worse than a lead's: fewer of them, less
// tightly (balm's slides along the tunnel read 0.62-0.71 and 0.081-0.104 m).
void explained_worse(Hypothesis& h) {
  h.context.common_inlier_ratio = 0.65;
  h.context.surface_rms_m = 0.10;
}

// The wide offset search (VerifyConfig::wide_search) is for a fit slid along a tunnel: one
// that fails min_eigenvalue, alone or with the path check, and nothing else.
TEST(Verify, AFitSlidIntoTheWallsIsWorthTheWideSearch) {
  VerifyConfig c;
  ASSERT_TRUE(c.wide_search) << "on by default";
  Hypothesis slide = hyp(0, 0, 5.0, 0.9, 0.56);
  judge(slide, c);
  EXPECT_TRUE(slid_into_walls(slide));
  Hypothesis into_walls = slide;  // slid 5-7 m: the peer's path crosses the tunnel's bends
  into_walls.quality.path_collisions = static_cast<size_t>(c.max_path_collisions) + 7;
  judge(into_walls, c);
  EXPECT_FALSE(fails_only_conditioning(into_walls));
  EXPECT_TRUE(slid_into_walls(into_walls));
  Hypothesis walls_only = into_walls;  // conditioned: not a slide, the path refutes it
  walls_only.quality.min_eigenvalue = 5.0;
  judge(walls_only, c);
  EXPECT_FALSE(slid_into_walls(walls_only));
  Hypothesis poor = into_walls;  // a fit that explains its common volume poorly is not carried
  poor.quality.common_inlier_ratio = 0.1;
  judge(poor, c);
  EXPECT_FALSE(slid_into_walls(poor));
  Hypothesis confirmation = slide;  // a confirmation's conditioning is its lead's to answer for
  confirmation.confirmation = true;
  judge(confirmation, c);
  EXPECT_FALSE(slid_into_walls(confirmation));
  Hypothesis passing = hyp(0, 0, 5.0, 0.9, 5.0);
  judge(passing, c);
  ASSERT_TRUE(passing.passes());
  EXPECT_FALSE(slid_into_walls(passing));
}

// Wide conditioning (VerifyConfig::wide_conditioning): a candidate failing min_eigenvalue
// alone is waived only when its own place passed the look-alike gate and its context fit
// holds its T12 conditioned at least kContextMinEigenvalue; nothing else is waived.
TEST(Verify, WideConditioningWaivesOnlyAHeldConditionedFitOfAPlaceWithoutLookAlike) {
  VerifyConfig c;
  ASSERT_TRUE(c.wide_conditioning) << "on by default";
  Hypothesis tunnel = hyp(0, 0, 5.0, 0.9, 0.56);  // a straight 10 m stretch
  tunnel.look_alike = look_alike_gate(0.8, c);
  judge(tunnel, c);
  EXPECT_FALSE(tunnel.passes()) << "no context fit: nothing to waive on";
  EXPECT_TRUE(fails_only_conditioning(tunnel));

  fit_context(tunnel, kContextMinEigenvalue + 7.0);
  judge(tunnel, c);
  const CheckResult& eig = tunnel.verdict[Check::min_eigenvalue];
  EXPECT_TRUE(tunnel.passes());
  EXPECT_FALSE(eig.passed) << "the check keeps its value and limit";
  EXPECT_DOUBLE_EQ(eig.value, 0.56);
  EXPECT_EQ(eig.waiver, Waiver::wide_conditioned);
  EXPECT_STREQ(to_string(eig.waiver), "wide_conditioned");

  Hypothesis weak = tunnel;  // the surroundings hold it, but no better than the tunnel's other stretches
  fit_context(weak, kContextMinEigenvalue - 0.1);
  judge(weak, c);
  EXPECT_FALSE(weak.passes());
  Hypothesis pulled = tunnel;  // conditioned, but elsewhere: the wide fit moved it beyond the bounds
  fit_context(pulled, kContextMinEigenvalue + 7.0, 2.0 * c.agree_translation_m);
  judge(pulled, c);
  EXPECT_FALSE(pulled.passes());
  Hypothesis repeated = tunnel;  // a lattice: the surroundings of a look-alike repeat too
  repeated.look_alike = look_alike_gate(0.2, c);
  judge(repeated, c);
  EXPECT_FALSE(repeated.passes());
  Hypothesis unchecked = tunnel;  // the gate not applied: not known to be free of look-alikes
  unchecked.look_alike = RuleResult{Rule::look_alike};
  judge(unchecked, c);
  EXPECT_FALSE(unchecked.passes());
  Hypothesis confirmation = tunnel;  // a confirmation's conditioning is its lead's to answer for
  confirmation.confirmation = true;
  judge(confirmation, c);
  EXPECT_FALSE(confirmation.passes());
  EXPECT_FALSE(fails_only_conditioning(confirmation));
  Hypothesis poor = tunnel;  // a fit that fails another check is not carried
  poor.quality.common_inlier_ratio = 0.1;
  judge(poor, c);
  EXPECT_FALSE(poor.passes());
  EXPECT_FALSE(fails_only_conditioning(poor));
  c.wide_conditioning = false;
  judge(tunnel, c);
  EXPECT_FALSE(tunnel.passes()) << "off: min_eigenvalue as before";
}

// The corridor grid (seed 20261215, run 72501, robot2[0,20) <- robot3[0,20)): a junction's
// look-alike, conditioned on its 10 m sphere, and beside it a corridor stretch conditioned
// only by its 25 m spheres, which hold that junction. The stretch repeats the junction's
// evidence: it counts as no second opinion, and the lead stays unconfirmed. As a rival it is
// counted in full.
TEST(Verify, AWideConditionedFitIsNoIndependentSupporter) {
  const VerifyConfig c;
  const Hypothesis junction = judged(hyp(0, 0, 5.0, 0.99, 32.0), c);
  const Hypothesis stretch = widened(hyp(1, 30, 5.1, 0.99, 0.62), 41.4, c, 0.64);
  ASSERT_TRUE(stretch.passes());
  ASSERT_EQ(stretch.verdict[Check::min_eigenvalue].waiver, Waiver::wide_conditioned);
  const Decision d = decide({junction, stretch}, c);
  EXPECT_EQ(d.outcome, Outcome::unconfirmed) << describe(d);
  EXPECT_EQ(d.best, 0);
  EXPECT_EQ(d.support, 0);
  ASSERT_EQ(d.supporters.size(), 2u) << "it agrees, and is listed";
  EXPECT_FALSE(d.supporters[1].independent);

  // Conditioned on its own sphere, the same stretch would be a second opinion.
  const Hypothesis room = judged(hyp(1, 30, 5.1, 0.99, 4.0), c);
  EXPECT_TRUE(decide({junction, room}, c).merged());

  // As a rival it counts: two agreeing fits (conditioned too weakly for the dominance rule
  // to discount it) have no more than twice its evidence.
  Hypothesis apart = stretch;
  apart.T_own_peer.translation().x() = 40.0;
  fit_context(apart, 41.4);
  judge(apart, c);
  ASSERT_TRUE(apart.passes());
  const Hypothesis weak_a = judged(hyp(0, 0, 5.0, 0.99, 2.0), c), weak_b = judged(hyp(2, 60, 5.0, 0.95, 2.0), c);
  const Decision r = decide({weak_a, weak_b, apart}, c);
  EXPECT_EQ(r.rivals, 1) << describe(r);
  EXPECT_EQ(r.outcome, Outcome::ambiguous);
}

// A fit conditioned only by its wide spheres, and the confirmations fitted for it, do not
// contest a lead its own 10 m sphere conditions better than a slide: without the waiver
// they would not have passed. The shape of test_merge_balm's 16-beam peer, seed 1: a lead
// conditioned 7.2, a waived stretch of tunnel agreeing with it, and that stretch's
// confirmation slid 1.8 m along the axis, alone in its group. A slide-grade lead is
// contested by them in full.
TEST(Verify, BorrowedConditioningDoesNotContestALeadItsOwnSphereConditions) {
  const VerifyConfig c;
  const auto merge_of = [&](double lead_eigenvalue) {
    Hypothesis lead = judged(hyp(0, 0, 5.0, 0.99, lead_eigenvalue), c);
    fit_context(lead, 22.0);
    const Hypothesis other = judged(hyp(2, 60, 5.0, 0.99, lead_eigenvalue), c);
    const Hypothesis stretch = widened(hyp(1, 30, 5.0, 0.99, 0.57), 23.7, c);
    EXPECT_EQ(stretch.verdict[Check::min_eigenvalue].waiver, Waiver::wide_conditioned);
    Hypothesis slid = confirmation_of(stretch, 40, 0.55, c);
    slid.T_own_peer.translation().x() = 6.8;
    judge_confirmation(slid, stretch, c);
    EXPECT_TRUE(slid.passes());
    return decide({lead, other, stretch, slid}, c);
  };
  const Decision d = merge_of(7.2);
  EXPECT_TRUE(d.merged()) << describe(d);
  EXPECT_EQ(d.best, 0);
  EXPECT_EQ(d.rivals, 0);
  EXPECT_EQ(d.discounted, 1);
  const Decision slide = merge_of(1.9);
  EXPECT_EQ(slide.outcome, Outcome::ambiguous) << describe(slide);
  EXPECT_EQ(slide.rivals, 1);
  EXPECT_EQ(slide.discounted, 0);
}

// A lead conditioned only on its wide spheres (Waiver::wide_conditioned) is read there by
// the strong-lead rule: its tunnel confirmation counts when the wide fit is conditioned and
// the lead explains its volume as a strong lead does; the inlier and fit-score limits stand.
TEST(Verify, AWideConditionedLeadIsReadOnItsWideSpheresByTheStrongLeadRule) {
  const VerifyConfig c;
  // balm own16 seed 20261215 seam 142: a straight stretch
  const Hypothesis lead = widened(hyp(0, 0, 5.0, 0.99, 0.57), 20.7, c);
  ASSERT_TRUE(lead.passes());
  ASSERT_EQ(lead.verdict[Check::min_eigenvalue].waiver, Waiver::wide_conditioned);
  const Hypothesis along = confirmation_of(lead, 10, 0.76, c);
  EXPECT_TRUE(along.passes());
  EXPECT_EQ(along.verdict[Check::min_eigenvalue].waiver, Waiver::strong_lead);
  const Decision d = decide({lead, along}, c);
  EXPECT_EQ(d.accepted, 0) << describe(d);
  EXPECT_EQ(d.strong_lead.rule, Rule::strong_lead) << "the eigenvalue limit passed, the fit score decided";
  // The eigenvalue limit it is read on: the wide one (a wide figure under it fails there).
  Hypothesis weaker = lead;
  weaker.context.min_eigenvalue = kContextMinEigenvalue - 1.0;
  const RuleResult eig = strong_lead_rule(weaker, along, c);
  EXPECT_EQ(eig.rule, Rule::strong_lead_eigenvalue);
  EXPECT_FALSE(eig.passed);
  EXPECT_DOUBLE_EQ(eig.value, kContextMinEigenvalue - 1.0);
  EXPECT_DOUBLE_EQ(eig.limit, kContextMinEigenvalue);

  // Read against the 10 m limit on its 10 m figure, the same lead is not strong.
  Hypothesis unwaived = lead;
  unwaived.context = ContextFit{};
  judge(unwaived, c);
  EXPECT_FALSE(unwaived.passes());
  // A waived lead that explains 85 % of its volume (the corridors' look-alike junctions) is no strong lead.
  const Hypothesis loose = widened(hyp(0, 0, 5.0, 0.85, 0.57), 20.7, c);
  ASSERT_TRUE(loose.passes());
  const Hypothesis along2 = confirmation_of(loose, 10, 0.76, c);
  EXPECT_FALSE(along2.passes());
  EXPECT_EQ(decide({loose, along2}, c).accepted, -1);
}

// Whether the decision came to `outcome` with `refuted` hypotheses refuted by the context
// rule; on failure it says the decision.
testing::AssertionResult outcome_refuting(const Decision& d, Outcome outcome, int refuted) {
  if (d.outcome == outcome && d.refuted == refuted) return testing::AssertionSuccess();
  return testing::AssertionFailure() << "wanted " << to_string(outcome) << ", " << refuted
                                     << " refuted; got " << describe(d);
}

// Two agreeing places against one slide of the tunnel, conditioned alike on 10 m spheres
// (neither discounted): 2 vs 1 is not more than twice, so without the context no merge.
std::vector<Hypothesis> right_pair_and_a_slide(const VerifyConfig& c) {
  return checked({hyp(0, 0, 5.0, 0.9, 8.0), hyp(1, 30, 5.1, 0.85, 6.0), hyp(2, 60, 11.6, 0.95, 4.3)}, c);
}

// The context rule: on the wide spheres the right lead holds every direction, the slide
// matches the walls but not the bends. A rival conditioned far less there is refuted.
TEST(Verify, ContextRefutesARivalItsSurroundingsDoNotHold) {
  const VerifyConfig c = context_on();
  auto hs = right_pair_and_a_slide(c);
  Decision d = decide(hs, c);
  ASSERT_EQ(d.outcome, Outcome::ambiguous) << describe(d);
  EXPECT_FALSE(d.context_rule.applied) << "no context fit yet";
  // The merge loop is asked for the leads' context fits, the strongest group's first.
  EXPECT_EQ(d.contested, (std::vector<int>{0, 2}));

  fit_context(hs[0], 20.0);
  fit_context(hs[2], 20.0 / kContextFactor - 1.0);
  explained_worse(hs[2]);
  d = decide(hs, c);
  EXPECT_EQ(d.outcome, Outcome::accepted) << describe(d);
  EXPECT_EQ(d.accepted, 0);
  EXPECT_EQ(d.refuted, 1);
  EXPECT_EQ(d.rivals, 0);
  EXPECT_EQ(d.discounted, 0);
  EXPECT_TRUE(d.contested.empty());
  EXPECT_TRUE(d.context_rule.applied);
  EXPECT_TRUE(d.context_rule.passed);
  EXPECT_EQ(d.context_rule.rule, Rule::context);
  EXPECT_DOUBLE_EQ(d.context_rule.value, 20.0);
  EXPECT_DOUBLE_EQ(d.context_rule.limit, 0.0) << "no rival left unrefuted";
  EXPECT_TRUE(d.rival_rule.passed);
}

// A rival the wide spheres hold about as well as the lead (a look-alike that continues as the
// place does) stays a rival: no merge.
TEST(Verify, ContextLeavesARivalHeldAsWellAsTheLead) {
  const VerifyConfig c = context_on();
  auto hs = right_pair_and_a_slide(c);
  fit_context(hs[0], 20.0);
  fit_context(hs[2], 20.0 / kContextFactor + 1.0);
  const Decision d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::ambiguous, 0));
  EXPECT_EQ(d.rivals, 1);
  EXPECT_TRUE(d.context_rule.applied);
  EXPECT_FALSE(d.context_rule.passed);
  EXPECT_DOUBLE_EQ(d.context_rule.limit, kContextFactor * (20.0 / kContextFactor + 1.0));
  EXPECT_EQ(d.contested, (std::vector<int>{0, 2})) << "still contested, each fitted once: nothing left to fit";
}

// A rival's wide fit is compared wherever it converged. Pulled off its T12 onto a place its
// surroundings hold well (often the right one, where the lead is) it is not refuted; pulled
// off and conditioned far less, it is.
TEST(Verify, ContextComparesARivalWhereverItsWideFitWent) {
  const VerifyConfig c = context_on();
  auto hs = right_pair_and_a_slide(c);
  fit_context(hs[0], 20.0);
  fit_context(hs[2], 25.0, 2.0 * c.agree_translation_m);
  EXPECT_EQ(context_status(hs[2], c), ContextStatus::failed) << "moved beyond the agreement bounds";
  Decision d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::ambiguous, 0));
  fit_context(hs[2], 20.0 / kContextFactor - 1.0, 2.0 * c.agree_translation_m);
  explained_worse(hs[2]);
  d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::accepted, 1));
}

// A rival whose wide fit its surroundings carried onto the lead's transform is no second
// place, however well they condition it there: the shape of balm peer16 seed 20261215 seam
// 39 (a rival 1.99 m / 4.96 deg off, its wide fit moved 2.04 m / 4.87 deg, conditioned 23.5
// against the lead's 26.3).
TEST(Verify, ContextRefutesARivalItsSurroundingsCarryOntoTheLead) {
  const VerifyConfig c = context_on();
  auto hs = right_pair_and_a_slide(c);
  fit_context(hs[0], 26.3);
  fit_context(hs[2], 23.5, hs[0].T_own_peer.translation().x() - hs[2].T_own_peer.translation().x());
  ASSERT_EQ(context_status(hs[2], c), ContextStatus::failed) << "moved off its own T12";
  Decision d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::accepted, 1));
  // Carried short of the lead's transform, it is compared as any rival: held as well, it stays.
  fit_context(hs[2], 23.5, 0.5 * (hs[0].T_own_peer.translation().x() - hs[2].T_own_peer.translation().x()));
  d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::ambiguous, 0));
}

// A confirmation that converged away from its lead is a rival of its own (never discounted);
// on the wide spheres it is judged like any rival (own16 seam 79 of the scoreboard: a slid
// candidate, discounted, whose confirmation landed 2.4 m off the truth and refused the right lead).
TEST(Verify, ContextJudgesAConfirmationThatIsARivalOfItsOwn) {
  const VerifyConfig c = context_on();
  auto hs = checked({hyp(0, 0, 5.0, 0.9, 8.0), hyp(1, 30, 5.1, 0.9, 8.0)}, c);
  Hypothesis away = confirmation_of(hs[0], 60, 1.0, c);
  away.T_own_peer.translation().x() = 12.0;
  hs.push_back(away);
  Decision d = decide(hs, c);
  ASSERT_EQ(d.outcome, Outcome::ambiguous) << describe(d);
  EXPECT_EQ(d.contested, (std::vector<int>{0, 2}));
  fit_context(hs[0], 20.0);
  fit_context(hs[2], 20.0 / kContextFactor - 1.0);
  explained_worse(hs[2]);
  d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::accepted, 1));
}

// A group is refuted by whichever held lead its surroundings carry it onto, the strongest
// group's or another's, and a group of confirmations alone as well as one with a lead: a
// confirmation whose wide fit goes onto a refuted group's transform is that group again.
TEST(Verify, AConfirmationCarriedOntoARefutedGroupIsRefutedWithIt) {
  const VerifyConfig c = context_on();
  auto hs = checked({hyp(0, 0, 5.0, 0.9, 8.0), hyp(1, 30, 5.1, 0.85, 6.0), hyp(2, 60, 11.6, 0.95, 4.3)}, c);
  Hypothesis away = confirmation_of(hs[0], 90, 8.0, c);
  away.T_own_peer.translation().x() = 20.0;
  hs.push_back(away);
  fit_context(hs[0], 30.0);
  // The slide's surroundings hold it (above kContextMinEigenvalue), but the right lead's
  // hold the right place more than kContextFactor times better, and explain it better.
  fit_context(hs[2], 13.0);
  explained_worse(hs[2]);
  ASSERT_EQ(context_status(hs[2], c), ContextStatus::passed);
  // The confirmation's wide fit goes onto the slide's transform, held there as well as the
  // right lead's own is not outdone: only the slide's surroundings refute it.
  fit_context(hs[3], 20.0, 11.6 - 20.0);
  Decision d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::accepted, 2));
  EXPECT_EQ(d.accepted, 0);
  EXPECT_EQ(d.rivals, 0);
  // Carried only half way, the confirmation is a place of its own: a rival, and no merge.
  fit_context(hs[3], 20.0, 0.5 * (11.6 - 20.0));
  d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::ambiguous, 1));
  EXPECT_EQ(d.rivals, 1);
}

// Weaker conditioning alone is no evidence against a rival: the surroundings must also
// explain it worse, fewer of them and less tightly. The corridor grid (scoreboard seed
// 20261215, case 72501 robot2[0,20) <- robot1[0,20)): a wrong 180 deg lead conditioned 27.6
// on the wide spheres, a wrong 90 deg rival 4.3, inlier ratios 0.94 against 0.76, but surface
// RMS 0.054 against the rival's 0.040. Refuting it published the flip, 48 m off.
TEST(Verify, ContextRefutesOnlyARivalItsSurroundingsExplainWorse) {
  const VerifyConfig c = context_on();
  auto hs = right_pair_and_a_slide(c);
  fit_context(hs[0], 27.6);
  hs[0].context.common_inlier_ratio = 0.94, hs[0].context.surface_rms_m = 0.054;
  fit_context(hs[2], 4.3);
  hs[2].context.common_inlier_ratio = 0.76, hs[2].context.surface_rms_m = 0.040;
  Decision d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::ambiguous, 0));
  // Fewer explained and less tightly: refuted.
  hs[2].context.surface_rms_m = 0.060;
  d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::accepted, 1));
  // More of them explained, though less tightly: not refuted.
  hs[2].context.surface_rms_m = 0.060, hs[2].context.common_inlier_ratio = 0.95;
  EXPECT_EQ(decide(hs, c).outcome, Outcome::ambiguous);
  EXPECT_FALSE(explains_worse(hs[0].context, hs[0].context)) << "a fit is not worse than itself";
}

// The strongest lead's own context check failing (its surroundings moved it, or hold it
// poorly) refutes nothing: still ambiguous, and no rival's context fit is asked for.
TEST(Verify, ContextOfAFailingLeadRefutesNothing) {
  const VerifyConfig c = context_on();
  for (const auto& [eigenvalue, moved] : {std::pair{20.0, 2.0 * c.agree_translation_m},
                                          std::pair{kContextMinEigenvalue - 0.5, 0.0}}) {
    auto hs = right_pair_and_a_slide(c);
    fit_context(hs[0], eigenvalue, moved);
    ASSERT_EQ(context_status(hs[0], c), ContextStatus::failed);
    Decision d = decide(hs, c);
    EXPECT_TRUE(d.contested.empty()) << "the rivals' fits could refute nothing";
    fit_context(hs[2], 0.1);
    d = decide(hs, c);
    EXPECT_TRUE(outcome_refuting(d, Outcome::ambiguous, 0));
    EXPECT_TRUE(d.context_rule.applied);
    EXPECT_FALSE(d.context_rule.passed);
    EXPECT_DOUBLE_EQ(d.context_rule.value, 0.0);
  }
}

// Where the own map repeats the lead's place (its look-alike gate fails), the surroundings
// of a look-alike repeat as the place's do (the corridor grid: wrong junctions conditioned
// 21-41 on the wide spheres, right ones 34-50): the context refutes nothing, and no wide
// fit is asked for.
TEST(Verify, ContextRefutesNothingWhereTheOwnMapRepeatsTheLeadsPlace) {
  const VerifyConfig c = context_on();
  auto hs = right_pair_and_a_slide(c);
  hs[0].look_alike = look_alike_gate(c.confirm_min_look_alike_q - 0.1, c);
  Decision d = decide(hs, c);
  EXPECT_TRUE(d.contested.empty());
  fit_context(hs[0], 20.0);
  fit_context(hs[2], 1.0);
  explained_worse(hs[2]);
  d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::ambiguous, 0));
  EXPECT_FALSE(d.context_rule.applied);
  hs[0].look_alike = look_alike_gate(c.confirm_min_look_alike_q + 0.1, c);
  EXPECT_EQ(decide(hs, c).outcome, Outcome::accepted);
}

// A 20-keyframe own map holds one junction of the corridor grid and no look-alike of it; the
// peer's longer map shows the lattice. With VerifyConfig::peer_look_alike the peer's gate
// counts as the own one does: the context refutes nothing.
TEST(Verify, ContextRefutesNothingWhereThePeerMapRepeatsTheLeadsPlace) {
  VerifyConfig c = context_on();
  auto hs = right_pair_and_a_slide(c);
  hs[0].look_alike = look_alike_gate(c.confirm_min_look_alike_q + 0.1, c);
  hs[0].peer_look_alike = look_alike_gate(c.confirm_min_look_alike_q - 0.1, c, Rule::peer_look_alike);
  fit_context(hs[0], 20.0);
  fit_context(hs[2], 1.0);
  explained_worse(hs[2]);
  EXPECT_EQ(decide(hs, c).outcome, Outcome::accepted) << "off: the own gate alone, which passes";
  c.peer_look_alike = true;
  const Decision d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::ambiguous, 0));
  EXPECT_TRUE(d.contested.empty());
}

// A rival without a context fit (its wide sphere did not come) is counted; so is every rival
// with the context rule off.
TEST(Verify, ContextRefutesOnlyWhatWasFittedAndOnlyWhenOn) {
  VerifyConfig c = context_on();
  auto hs = right_pair_and_a_slide(c);
  fit_context(hs[0], 20.0);
  hs[2].context.asked = true;  // asked, nothing to fit
  EXPECT_EQ(context_status(hs[2], c), ContextStatus::not_fitted);
  Decision d = decide(hs, c);
  EXPECT_TRUE(outcome_refuting(d, Outcome::ambiguous, 0));
  fit_context(hs[2], 1.0);
  explained_worse(hs[2]);
  EXPECT_EQ(decide(hs, c).refuted, 1) << "on, it would be refuted";
  c.context = false;
  d = decide(hs, c);
  EXPECT_EQ(d.outcome, Outcome::ambiguous) << describe(d);
  EXPECT_FALSE(d.context_rule.applied);
  EXPECT_TRUE(d.contested.empty());
}

// The context rule between any two groups, before the strongest is chosen: the shape of balm own16 seed 7
// seam 94. Two agreeing slides of a straight stretch (10 m conditioning 1.23 and 1.67, 6.5 m
// off) outnumber the one right fit, conditioned only on its wide spheres (23.8). The slides'
// own surroundings do not hold them (6.6) and explain them worse: they are refuted, and the
// right fit leads, as strong as its own evidence.
TEST(Verify, ASurroundingsHeldFitRefutesTheSlidesThatOutnumberIt) {
  const VerifyConfig c = context_on();
  const auto decide_with = [&](double slide_wide, double right_look_alike) {
    Hypothesis slide = judged(hyp(0, 0, 6.5, 0.9, 1.23), c);
    const Hypothesis along = judged(hyp(1, 30, 6.6, 0.9, 1.67), c);
    fit_context(slide, slide_wide);
    explained_worse(slide);
    const Hypothesis right = widened(hyp(2, 60, 0.0, 0.9, 0.62), 23.8, c, right_look_alike);
    return decide({slide, along, right, confirmation_of(right, 90, 6.7, c, 0.85)}, c);
  };
  const Decision d = decide_with(6.6, 0.8);
  EXPECT_EQ(d.outcome, Outcome::accepted) << describe(d);
  EXPECT_EQ(d.accepted, 2);
  EXPECT_EQ(d.refuted, 1);
  EXPECT_EQ(d.rivals, 0);
  // Held half as well as the right fit, the slides stay: two against one is no merge.
  const Decision held = decide_with(23.8 / kContextFactor + 0.5, 0.8);
  EXPECT_TRUE(outcome_refuting(held, Outcome::ambiguous, 0));
  // Where the own map repeats the right fit's place, its surroundings repeat too.
  const Decision repeated = decide_with(6.6, 0.1);
  EXPECT_EQ(repeated.refuted, 0) << describe(repeated);
  EXPECT_FALSE(repeated.merged());
}

// A lead that a held fit does not contest (on borrowed conditioning, Waiver::wide_conditioned)
// still has its own surroundings asked: they may refute it.
TEST(Verify, AHeldFitThatDoesNotContestStillHasTheLeadsSurroundingsAsked) {
  const VerifyConfig c = context_on();
  Hypothesis flip = judged(hyp(0, 0, 20.8, 0.9, 2.05), c);  // conditioned just above a slide
  const Hypothesis right = widened(hyp(1, 60, 0.0, 0.9, 0.62), 23.8, c);
  std::vector<Hypothesis> hs{flip, right};
  Decision d = decide(hs, c);
  EXPECT_EQ(d.best, 0) << describe(d);
  EXPECT_EQ(d.discounted, 1) << "the waived fit does not contest an own-conditioned lead";
  EXPECT_EQ(d.contested, std::vector<int>{0});
  fit_context(hs[0], 5.0);
  explained_worse(hs[0]);
  d = decide(hs, c);
  EXPECT_EQ(d.best, 1) << describe(d);
  EXPECT_EQ(d.refuted, 1);
  EXPECT_EQ(d.outcome, Outcome::unconfirmed) << "the right fit alone: no support";
  EXPECT_TRUE(d.contested.empty());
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
  judge(h, VerifyConfig{});
  EXPECT_FALSE(h.passes());
  EXPECT_EQ(failed(h), std::vector<Check>{Check::path_collisions});
  // A gap in the keyframes is not sampled: the robot may have gone round.
  const std::vector<Eigen::Vector3d> gap{{0, 0, 1}, {10, 0, 1}};
  EXPECT_EQ(check_peer_path(own, gap, across, 0.2).samples, 2u);
}

// Drifted maps bend: a right local fit's path, far from its site, drifts onto own walls. That
// is a graze the bend allowance moves off (VerifyConfig::path_grazes); a path through a wall
// at the same distance is a crossing, and still counts. The rigid check counts both.
TEST(FreeSpace, DriftedPathGrazesFarWallsButMayNotCrossThem) {
  // Own map: a corridor along x, 40 m long, walls at y = +-1.5, floor and roof (0.1 m grid).
  VoxelMap own(0.1);
  Cloud surfaces;
  for (double x = 0; x <= 40.0; x += 0.1) {
    for (double z = 0; z <= 2.5; z += 0.1) surfaces.emplace_back(x, -1.5, z), surfaces.emplace_back(x, 1.5, z);
    for (double y = -1.4; y <= 1.4; y += 0.1) surfaces.emplace_back(x, y, 0.0), surfaces.emplace_back(x, y, 2.5);
  }
  own.insert(surfaces);
  // The peer's path as its drifted map has it, 1 m high, keyframes 1 m apart, fitted right
  // at its first keyframe (T12 = identity there): straight for 20 m, then bending towards
  // the y = 1.5 wall, 0.1 m a metre, and running along it 1.4 m off the axis: 0.1 m from
  // the wall, within the clearance, from 33 m on.
  std::vector<Eigen::Vector3d> drifted;
  for (int k = 0; k <= 38; ++k) drifted.emplace_back(k, std::clamp(0.1 * (k - 20), 0.0, 1.4), 1.0);
  // A wrong place: the same start, turned 45 deg at 30 m, straight through the wall.
  std::vector<Eigen::Vector3d> crossing;
  for (int k = 0; k <= 30; ++k) crossing.emplace_back(k, 0.0, 1.0);
  for (int k = 1; k <= 4; ++k) crossing.emplace_back(30 + k, k, 1.0);
  const VerifyConfig c;
  const PathBend bend{drifted.front(), c.bend_m_per_m, c.max_bend_m, c.path_graze_window_m};
  const auto limit = static_cast<size_t>(c.max_path_collisions);

  const PathCheck rigid = check_peer_path(own, drifted, Pose::Identity(), c.path_clearance_m);
  EXPECT_GT(rigid.collisions, 40u) << "the rigid check holds the drifted path to one transform";
  const PathCheck bent = check_peer_path(own, drifted, Pose::Identity(), c.path_clearance_m, bend, limit);
  EXPECT_EQ(bent.collisions, 0u) << bent.grazes << " grazes";
  EXPECT_EQ(bent.grazes, rigid.collisions);
  EXPECT_EQ(bent.samples, rigid.samples);

  const PathCheck cross = check_peer_path(own, crossing, Pose::Identity(), c.path_clearance_m,
                                          PathBend{crossing.front(), c.bend_m_per_m, c.max_bend_m, c.path_graze_window_m}, limit);
  EXPECT_GT(cross.collisions, limit) << "a wall crossing 30 m from the site is no graze";
  // Near the site the allowance is nothing: the same graze 2 m from it counts.
  const PathBend near{drifted.back() - Eigen::Vector3d(2, 0, 0), c.bend_m_per_m, c.max_bend_m, c.path_graze_window_m};
  EXPECT_GT(check_peer_path(own, drifted, Pose::Identity(), c.path_clearance_m, near, limit).collisions, limit);

  // And verification judges what the check counted.
  Hypothesis h = hyp(0, 0, 0, 0.99, 5.0);
  h.quality.path_samples = bent.samples;
  h.quality.path_collisions = bent.collisions;
  judge(h, c);
  EXPECT_TRUE(h.passes());
  h.quality.path_collisions = cross.collisions;
  judge(h, c);
  EXPECT_EQ(failed(h), std::vector<Check>{Check::path_collisions});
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
  EXPECT_TRUE(hs[0].passes());
  EXPECT_FALSE(hs[1].passes());
  EXPECT_EQ(failed(hs[1]), std::vector<Check>{Check::surface_rms});
}

TEST(Verify, SurfaceLimitFollowsTheOwnSurfaceThickness) {
  const VerifyConfig c;
  // A drift-blurred map: the right fit lies 7 cm from a surface 5 cm thick.
  Hypothesis thick = hyp(0, 0, 0);
  thick.quality.surface_rms_m = 0.07;
  thick.quality.surface_noise_m = 0.05;
  judge(thick, c);
  EXPECT_TRUE(thick.passes());
  EXPECT_DOUBLE_EQ(thick.verdict[Check::surface_rms].limit, c.surface_noise_factor * 0.05);
  EXPECT_DOUBLE_EQ(surface_rms_limit(thick.quality, c), c.surface_noise_factor * 0.05);
  // The same distance from a thin surface is a look-alike: the fixed limit holds.
  Hypothesis thin = thick;
  thin.quality.surface_noise_m = 0.01;
  judge(thin, c);
  EXPECT_EQ(failed(thin), std::vector<Check>{Check::surface_rms});
  EXPECT_DOUBLE_EQ(thin.verdict[Check::surface_rms].limit, c.max_surface_rms_m);
  // Beyond the thickness allowance a thick surface fails too.
  Hypothesis far = thick;
  far.quality.surface_rms_m = 0.12;
  judge(far, c);
  EXPECT_EQ(failed(far), std::vector<Check>{Check::surface_rms});
  EXPECT_LT(far.verdict[Check::surface_rms].margin(), 0.0);
}

TEST(Verify, SurfaceLimitFollowsTheThickerSurface) {
  const VerifyConfig c;
  // Both maps drift: the own surface 3 cm thick, the peer's 5 cm (it drove further). The
  // right fit lies 7 cm from the own surface: as far as the peer's thickness allows, beyond
  // the own's (1.6 x 3 cm) and the fixed limit.
  Hypothesis right = hyp(0, 0, 0);
  right.quality.surface_rms_m = 0.07;
  right.quality.surface_noise_m = 0.03;
  right.quality.peer_noise_m = 0.05;
  judge(right, c);
  EXPECT_TRUE(right.passes()) << "the peer's thickness counts as the own one does";
  EXPECT_DOUBLE_EQ(right.verdict[Check::surface_rms].limit, c.surface_noise_factor * 0.05);
  // The same thickness either way round gives the same limit.
  Hypothesis swapped = right;
  std::swap(swapped.quality.surface_noise_m, swapped.quality.peer_noise_m);
  judge(swapped, c);
  EXPECT_DOUBLE_EQ(swapped.verdict[Check::surface_rms].limit, right.verdict[Check::surface_rms].limit);
  // A wrong place of thick maps lies farther than either surface is thick.
  Hypothesis wrong = right;
  wrong.quality.surface_rms_m = 0.09;
  EXPECT_EQ(failed(judged(wrong, c)), std::vector<Check>{Check::surface_rms});
  // Two thin surfaces: the fixed limit holds, whichever side is measured.
  Hypothesis thin = right;
  thin.quality.surface_noise_m = 0.01, thin.quality.peer_noise_m = 0.02;
  judge(thin, c);
  EXPECT_EQ(failed(thin), std::vector<Check>{Check::surface_rms});
  EXPECT_DOUBLE_EQ(thin.verdict[Check::surface_rms].limit, c.max_surface_rms_m);
}

// Drift blurs both maps: two surfaces that coincide leave each 1 m patch's inliers spread
// about the wall with a mean near zero. A fit over the surface limit whose patches' mean
// offsets are a small share of its misfit is waived (Waiver::blurred_surface); a wrong place
// offsets whole patches, and a misfit far over the limit is more than blur.
TEST(Verify, ABlurredSurfaceIsWaivedAndAnOffsetOneIsNot) {
  const VerifyConfig c;
  Hypothesis blurred = hyp(0, 0, 0);
  blurred.quality.surface_noise_m = 0.040, blurred.quality.peer_noise_m = 0.045;  // limit 0.072 m
  blurred.quality.surface_rms_m = 0.098;
  blurred.quality.surface_bend_m = 0.032;
  blurred.quality.surface_points = 1000, blurred.quality.surface_bend_points = 950;
  judge(blurred, c);
  const CheckResult& s = blurred.verdict[Check::surface_rms];
  EXPECT_FALSE(s.passed);
  EXPECT_EQ(s.waiver, Waiver::blurred_surface);
  EXPECT_STREQ(to_string(s.waiver), "blurred_surface");
  EXPECT_TRUE(blurred.passes());
  // Whole patches offset: a wrong place, however thick the walls.
  Hypothesis offset = blurred;
  offset.quality.surface_bend_m = 0.060;
  EXPECT_EQ(failed(judged(offset, c)), std::vector<Check>{Check::surface_rms});
  // Far over the limit: more than the blur, however spread.
  Hypothesis far = blurred;
  far.quality.surface_rms_m = 0.12, far.quality.surface_bend_m = 0.02;
  EXPECT_EQ(failed(judged(far, c)), std::vector<Check>{Check::surface_rms});
  // Patches too small to carry a mean hold too little of the sample to tell.
  Hypothesis sparse = blurred;
  sparse.quality.surface_bend_points = 300;
  EXPECT_EQ(failed(judged(sparse, c)), std::vector<Check>{Check::surface_rms});
  // Off.
  VerifyConfig off = c;
  off.blurred_surface_bend_share = 0.0;
  Hypothesis unwaived = blurred;
  judge(unwaived, off);
  EXPECT_EQ(failed(unwaived), std::vector<Check>{Check::surface_rms});
  EXPECT_FALSE(blurred_surface(unwaived.quality, off));
  EXPECT_TRUE(blurred_surface(blurred.quality, c));
}

TEST(Overlap, MeasuresTheOwnSurfaceThicknessAndTheBend) {
  // A floor whose own samples lie +-4 cm about z = 0 (a map blurred by drift).
  Cloud thin, thick, peer;
  for (int i = -60; i <= 60; ++i)
    for (int j = -60; j <= 60; ++j) {
      const float x = i * 0.1f, y = j * 0.1f;
      thin.emplace_back(x, y, 0.0f);
      thick.emplace_back(x, y, ((i + 2 * j) % 3 - 1) * 0.04f);
      peer.emplace_back(x + 0.05f, y + 0.05f, 0.0f);
    }
  const Eigen::Vector3d centre(0, 0, 1);
  const OverlapStats on_thin = OverlapChecker(thin, centre, 6.0, 0.3).check(peer, Pose::Identity());
  const OverlapStats on_thick = OverlapChecker(thick, centre, 6.0, 0.3).check(peer, Pose::Identity());
  EXPECT_LT(on_thin.surface_noise_m, 0.005);
  EXPECT_GT(on_thick.surface_noise_m, 0.02);
  EXPECT_LT(on_thick.surface_noise_m, 0.05);
  EXPECT_LT(on_thin.surface_bend_m, 0.005) << "one rigid transform: no patch is offset";
  // The peer bent against the own floor: tilted 0.5 deg about y, its offset grows with x.
  Pose tilt = Pose::Identity();
  tilt.linear() = Eigen::AngleAxisd(0.5 * M_PI / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const OverlapStats bent = OverlapChecker(thin, centre, 6.0, 0.3).check(peer, tilt);
  EXPECT_GT(bent.surface_bend_m, 0.01);
  EXPECT_NEAR(bent.surface_bend_m, bent.surface_rms_m, 0.005) << "all of the misfit is the bend";
}

TEST(Overlap, MeasuresThePeerSurfaceThickness) {
  // The own floor is thin, the peer's blurred by drift (+-4 cm about z = 0): the thickness
  // of each side is its own, and moving the peer rigidly does not change the peer's.
  Cloud thin, thick;
  for (int i = -60; i <= 60; ++i)
    for (int j = -60; j <= 60; ++j) {
      const float x = i * 0.1f, y = j * 0.1f;
      thin.emplace_back(x, y, 0.0f);
      thick.emplace_back(x + 0.05f, y + 0.05f, ((i + 2 * j) % 3 - 1) * 0.04f);
    }
  const Eigen::Vector3d centre(0, 0, 1);
  const OverlapStats thick_peer = OverlapChecker(thin, centre, 6.0, 0.3).check(thick, Pose::Identity());
  EXPECT_LT(thick_peer.surface_noise_m, 0.005);
  EXPECT_GT(thick_peer.peer_noise_m, 0.02);
  EXPECT_LT(thick_peer.peer_noise_m, 0.05);
  const OverlapStats thin_peer = OverlapChecker(thick, centre, 6.0, 0.3).check(thin, Pose::Identity());
  EXPECT_LT(thin_peer.peer_noise_m, 0.005);
  EXPECT_GT(thin_peer.surface_noise_m, 0.02);
  // The peer cloud given in a frame 1 m up and turned 30 deg, and the T12 that undoes it.
  Pose moved = Pose::Identity();
  moved.linear() = Rz(30.0 * M_PI / 180.0);
  moved.translation() = Eigen::Vector3d(0.0, 0.0, 1.0);
  Cloud thick_moved;
  for (const auto& p : thick) thick_moved.push_back((moved.cast<float>() * p));
  const OverlapStats again = OverlapChecker(thin, centre, 6.0, 0.3).check(thick_moved, moved.inverse());
  EXPECT_NEAR(again.peer_noise_m, thick_peer.peer_noise_m, 0.005);
}

TEST(Verify, DriftedLocalFitsAgreeAndTheBendIsReported) {
  VerifyConfig c;
  c.bend_m_per_m = 0.02, c.bend_deg_per_m = 0.1;
  // Two right local fits of drifted maps, 20 m apart: the maps bent 3 deg about the middle,
  // so each fit puts the other's data 0.52 m off (beyond agree(), within agree_bent()).
  Hypothesis a = hyp(0, 0, 5.0), b = hyp(1, 20, 5.0);
  const Eigen::Vector3d at_b = b.peer_position, mid = 0.5 * (a.peer_position + at_b);
  Pose bend = Pose::Identity();
  bend.linear() = Rz(3.0 * M_PI / 180.0);
  bend.translation() = mid - bend.linear() * mid;
  b.T_own_peer = a.T_own_peer * bend;
  EXPECT_FALSE(agree(a.T_own_peer, b.T_own_peer, at_b, c));
  EXPECT_TRUE(agree_bent(a.T_own_peer, a.peer_position, b.T_own_peer, at_b, c));
  const auto hs = checked({a, b}, c);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.outcome, Outcome::accepted);
  EXPECT_EQ(d.groups, 1);
  EXPECT_NEAR(d.bend.rotation_deg, 3.0, 1e-6);
  EXPECT_NEAR(d.bend.translation_m, 0.52, 0.01);
  const Hypothesis& lead = hs[d.best];
  const Hypothesis& other = hs[1 - d.best];
  EXPECT_NEAR(d.bend.translation_m, (lead.T_own_peer * other.peer_position - other.T_own_peer * other.peer_position).norm(),
              1e-9);
  EXPECT_NEAR(d.bend.over_m, (other.peer_position - lead.peer_position).norm(), 1e-9);
  // A slide along a tunnel (3 m) or a second place is no bend, however far apart.
  Hypothesis slid = hyp(1, 20, 8.0);
  EXPECT_FALSE(agree_bent(a.T_own_peer, a.peer_position, slid.T_own_peer, slid.peer_position, c));
  EXPECT_EQ(decide(checked({a, slid}, c), c).outcome, Outcome::ambiguous);
  // Close sites get no allowance: the bend is the distance's.
  Hypothesis near = b;
  near.peer_position = a.peer_position + Eigen::Vector3d(0.1, 0, 0);
  EXPECT_FALSE(agree_bent(a.T_own_peer, a.peer_position, near.T_own_peer, near.peer_position, c));
}

TEST(Verify, DriftedLocalFitsFarApartAgreeByDefault) {
  const VerifyConfig c;
  // Two right local fits of drifted maps 35 m apart (peer map), as on the simulator's 0.5 %
  // drift: the maps turned 1.2 deg between the sites, so the lead's T12 puts the other
  // site's data 0.73 m from where that site's own fit does. One map, bent: one group.
  Hypothesis a = hyp(0, 0, 5.0), b = hyp(1, 35, 5.0);
  Pose turn = Pose::Identity();
  turn.linear() = Rz(1.2 * M_PI / 180.0);
  turn.translation() = a.peer_position - turn.linear() * a.peer_position;
  b.T_own_peer = a.T_own_peer * turn;
  EXPECT_GT((a.T_own_peer * b.peer_position - b.T_own_peer * b.peer_position).norm(), c.agree_translation_m);
  EXPECT_TRUE(agree_bent(a.T_own_peer, a.peer_position, b.T_own_peer, b.peer_position, c));
  const auto hs = checked({a, b}, c);
  const Decision d = decide(hs, c);
  EXPECT_EQ(d.outcome, Outcome::accepted);
  EXPECT_EQ(d.groups, 1);
  EXPECT_NEAR(d.bend.translation_m, 0.733, 0.005);
  EXPECT_NEAR(d.bend.over_m, 35.0, 1e-9);
  // The rotation bound does not widen: a fit turned 2.5 deg from the lead, 10 m away, is
  // another transform, though its data lands within the translation's allowance (0.44 m).
  Hypothesis turned = hyp(1, 10, 5.0);
  Pose more = Pose::Identity();
  more.linear() = Rz(2.5 * M_PI / 180.0);
  more.translation() = turned.peer_position - more.linear() * turned.peer_position;
  turned.T_own_peer = a.T_own_peer * more;
  EXPECT_LT((a.T_own_peer * a.peer_position - turned.T_own_peer * a.peer_position).norm(),
            c.agree_translation_m + c.bend_m_per_m * 10.0);
  EXPECT_FALSE(agree_bent(a.T_own_peer, a.peer_position, turned.T_own_peer, turned.peer_position, c));
  EXPECT_EQ(decide(checked({a, turned}, c), c).outcome, Outcome::ambiguous);
  // Near sites get little allowance: 0.7 m apart at sites 5 m apart is no bend.
  Hypothesis near = hyp(1, 5, 5.7);
  EXPECT_FALSE(agree_bent(a.T_own_peer, a.peer_position, near.T_own_peer, near.peer_position, c));
  // A slide along a tunnel (3 m) is no bend, however far apart.
  Hypothesis slid = hyp(1, 35, 8.0);
  EXPECT_EQ(decide(checked({a, slid}, c), c).outcome, Outcome::ambiguous);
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

// The overlap check visits a point's 3x3x3 (inliers) and 5x5x5 (normals) blocks through
// per-axis floors (voxel_coords_around()); they must be the cells voxel_key() gives the
// block's points, or a point on a cell boundary is looked up in the wrong cell. A build
// that contracts x + d * step into a fused multiply-add in one path and not the other
// would break this; points on and next to boundaries are where it shows.
TEST(Overlap, BlockCellsAreTheCellsOfTheBlocksPoints) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> coord(-60.0f, 60.0f);
  std::uniform_int_distribution<int> cell(-400, 400);
  for (const float voxel : {0.3f, 0.1f, 1.0f / 3.0f}) {
    const float inv = 1.0f / voxel;
    for (int i = 0; i < 4000; ++i) {
      // Half the points exactly on a cell boundary, the other half anywhere.
      const Eigen::Vector3f p = i % 2 ? Eigen::Vector3f(coord(rng), coord(rng), coord(rng))
                                      : Eigen::Vector3f(cell(rng) * voxel, cell(rng) * voxel, coord(rng));
      int64_t kx[5], ky[5], kz[5];
      voxel_coords_around<2>(p.x(), voxel, inv, kx);
      voxel_coords_around<2>(p.y(), voxel, inv, ky);
      voxel_coords_around<2>(p.z(), voxel, inv, kz);
      for (int dx = -2; dx <= 2; ++dx)
        for (int dy = -2; dy <= 2; ++dy)
          for (int dz = -2; dz <= 2; ++dz) {
            const Eigen::Vector3f q = p + Eigen::Vector3f(dx, dy, dz) * voxel;
            ASSERT_EQ(voxel_key_of(kx[dx + 2], ky[dy + 2], kz[dz + 2]), voxel_key(q, inv))
                << "voxel " << voxel << " point " << p.transpose() << " offset " << dx << " " << dy << " " << dz;
          }
    }
  }
}

}  // namespace
}  // namespace frame
