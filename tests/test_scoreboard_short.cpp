// The short form of the merge-quality scoreboard (bench/bench_scoreboard, issue 13): a few
// cases of every group, each asserting no wrong merge and a recall floor. The floor is the
// issue's target where the engine reaches it, else the recall it reaches today on these
// seeds, less one case where it reaches two or more (a regression bound). A group printed
// "below issue 13's target" is open work; a floor of 0 (own side at 16 beams, gallery)
// asserts "never wrong" only. The full groups (20 cases each): `bench/bench_scoreboard`.
// Its seeds are not the full scoreboard's default, nor the other tests'.
#include "bench/scoreboard.hpp"
#include "test_util.hpp"

#include <cmath>

namespace frame {
namespace {

using namespace scoreboard;

constexpr uint64_t kSeed = 7713;

// At least `floor` of the truly overlapping cases merged right, none wrong; the issue's
// target (a fraction) is printed when missed.
void expect_group(const GroupResult& g, int floor, double target) {
  print_header();
  print_group(g);
  print_diagnosis(g);
  for (const CaseResult& c : g.cases)
    EXPECT_FALSE(c.wrong) << g.name << " " << c.label << ": a wrong merge, T_e " << c.te << " m, R_e " << c.re
                          << " deg";
  ASSERT_GT(g.overlapping(), 0) << g.name << ": no case overlaps, nothing tested";
  EXPECT_GE(g.right(), floor) << g.name << ": recall " << g.right() << "/" << g.overlapping() << " below the floor "
                              << floor;
  const int wanted = static_cast<int>(std::floor(target * g.overlapping() + 1e-9));
  if (g.right() < wanted)
    std::printf("%s: %d/%d right, below issue 13's target %d (open)\n", g.name.c_str(), g.right(), g.overlapping(),
                wanted);
}

const BalmData& balm(const DescriptorBackend& backend) {
  static const BalmData b = load_balm(test::data_path("balm"), backend);
  return b;
}

class ScoreboardBalm : public ::testing::TestWithParam<BalmKind> {};

TEST_P(ScoreboardBalm, RecallAndNeverWrong) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const auto backend = make_descriptor_backend({});
  const BalmKind kind = GetParam();
  // Issue 13: 19/20 for one sensor and either side thinned, 18/20 with keyframes 4-6 m apart;
  // both sides thinned is no target of the issue, and is held to the one-side figure.
  const double target = kind == BalmKind::Far ? 0.90 : 0.95;
  // Of 4 cases today: same 3, own 16 beams 0, peer 16 beams 1, 4-6 m apart 2, both 16 beams 4.
  const int floor = kind == BalmKind::Same     ? 3
                    : kind == BalmKind::Peer16 ? 1
                    : kind == BalmKind::Far    ? 1
                    : kind == BalmKind::Both16 ? 3
                                               : 0;
  expect_group(run_balm_group(balm(*backend), kind, 4, kSeed + static_cast<int>(kind), *backend, {}, true), floor,
               target);
}

INSTANTIATE_TEST_SUITE_P(Groups, ScoreboardBalm,
                         ::testing::Values(BalmKind::Same, BalmKind::Own16, BalmKind::Peer16, BalmKind::Far,
                                           BalmKind::Both16),
                         [](const auto& info) {
                           switch (info.param) {
                             case BalmKind::Same: return std::string("Same");
                             case BalmKind::Own16: return std::string("Own16Beams");
                             case BalmKind::Peer16: return std::string("Peer16Beams");
                             case BalmKind::Far: return std::string("Keyframes4to6mApart");
                             case BalmKind::Both16: return std::string("Both16Beams");
                           }
                           return std::string("Unknown");
                         });

// Issue 13: drift 0.5 % at least 18/20, 1 % at least 15/20 (error within the drift at the
// matched peer keyframe: judge_drifted()), gallery 15/20 within 0.10 m / 0.5 deg. Today: 3 of 3,
// 2 of 3, 0 of 3.
TEST(ScoreboardSim, Drift05Percent) {
  const auto backend = make_descriptor_backend({});
  expect_group(run_sim_pairs("drift-0.5%", pair_config(0.005, sim::PathMode::Overlap, 120), {kSeed, kSeed + 1, kSeed + 2},
                             0.20, 1.0, *backend, {}, true),
               2, 0.90);
}

TEST(ScoreboardSim, Drift1Percent) {
  const auto backend = make_descriptor_backend({});
  expect_group(run_sim_pairs("drift-1%", pair_config(0.01, sim::PathMode::Overlap, 120), {kSeed + 3, kSeed + 4, kSeed + 5},
                             0.20, 1.0, *backend, {}, true),
               1, 0.75);
}

TEST(ScoreboardSim, GalleryNeverWrongRecallOpen) {
  const auto backend = make_descriptor_backend({});
  expect_group(run_sim_pairs("gallery", pair_config(0.0, sim::PathMode::Gallery, 120), {kSeed + 6, kSeed + 7, kSeed + 8},
                             0.10, 0.5, *backend, {}, true),
               0, 0.75);
}

// The diagnosis names the stage that lost a case: a fit that landed right is a loss in
// verification even when no candidate passed the place check (its keyframes farther apart
// than place_m, its spheres sharing the place); without one, registration when a candidate
// paired the place and retrieval when none did.
TEST(ScoreboardDiagnosis, ARightFitIsAVerificationLossWhereverItsKeyframesAre) {
  Pose truth = Pose::Identity();
  truth.translation() = Eigen::Vector3d(30.0, -4.0, 0.5);
  Hypothesis right;
  right.candidate = 0;
  right.T_own_peer = truth;
  Hypothesis off = right;
  off.candidate = 1;
  off.T_own_peer.translation() += Eigen::Vector3d(12.0, 0.0, 0.0);
  MergeOutcome m;
  CaseResult c;
  c.allow_t = 0.20;
  c.allow_r = 1.0;

  c.place_found = false;
  m.hypotheses = {off, right};
  classify_failure(c, m, truth);
  EXPECT_EQ(c.failure, Failure::verification) << "a right fit, no candidate within place_m";
  c.place_found = true;
  classify_failure(c, m, truth);
  EXPECT_EQ(c.failure, Failure::verification);

  m.hypotheses = {off};
  classify_failure(c, m, truth);
  EXPECT_EQ(c.failure, Failure::registration) << "the place paired, no fit landed right";
  c.place_found = false;
  classify_failure(c, m, truth);
  EXPECT_EQ(c.failure, Failure::retrieval) << "no candidate paired the place, no fit landed right";
}

// A merge of drifted maps is judged where it was made, at the matched peer keyframe: a fit
// 0.05 m / 0.4 deg off the local truth there is right, though its rotation moves the peer
// frame's origin, 100 m away, 0.7 m; one 1.2 m off the local truth there is wrong.
TEST(ScoreboardJudge, ADriftedMergeIsJudgedAtItsMatchedKeyframe) {
  Pose truth = Pose::Identity();
  truth.translation() = Eigen::Vector3d(30.0, -4.0, 0.5);
  // The drifted maps' local truth at the place: 0.3 m and 0.5 deg from the start-frame one.
  Pose drift = Pose::Identity();
  drift.linear() = Eigen::AngleAxisd(0.5 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  drift.translation() = Eigen::Vector3d(0.3, 0.0, 0.0);
  const Pose local = drift * truth;
  const Eigen::Vector3d site(100.0, 0.0, 0.0);  // the matched peer keyframe, peer map frame
  // Turned 0.4 deg about the site and moved 0.05 m there.
  Pose turn = Pose::Identity();
  turn.linear() = Eigen::AngleAxisd(-0.4 * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d at = local * site;
  turn.translation() = at - turn.linear() * at + Eigen::Vector3d(0.0, 0.05, 0.0);
  MergeOutcome m;
  m.status = MergeStatus::Merged;
  m.T_own_peer = turn * local;

  CaseResult c;
  judge_drifted(c, m, truth, local, site, 0.20, 1.0);
  EXPECT_TRUE(c.right) << "T_e " << c.te << " m against " << c.allow_t << " m";
  EXPECT_FALSE(c.wrong);
  EXPECT_NEAR(c.te, (truth * site - m.T_own_peer * site).norm(), 1e-9);
  // Read at the peer frame's origin, with the drift there, the same merge is not right.
  EXPECT_GT(c.te_origin, 0.20 + translation_error(truth, local)) << "at the origin: " << c.te_origin << " m";

  turn.translation() += Eigen::Vector3d(0.0, 1.15, 0.0);
  m.T_own_peer = turn * local;
  CaseResult off;
  judge_drifted(off, m, truth, local, site, 0.20, 1.0);
  EXPECT_FALSE(off.right);
  EXPECT_TRUE(off.wrong) << "1.2 m off the local truth at the matched keyframe";
}

}  // namespace
}  // namespace frame
