// The merge of two drifted maps whose surfaces are blurred (VerifyConfig::
// blurred_surface_bend_share, Waiver::blurred_surface): the scoreboard's drift-1 % group,
// seed 99, its 15th case (simulator seed 30914). Both robots drift 1 %; where their paths
// meet, each map's walls are a few centimetres thick, and the right fits lie 0.098-0.105 m
// from the own walls against a limit of 0.078 m (1.6 times the thicker surface). Their misfit
// is the blur: the 1 m patches' mean offsets are 0.032 m, a third of it. A wrong place
// offsets whole patches.
#include "bench/scoreboard.hpp"
#include "test_util.hpp"

namespace frame {
namespace {

using namespace scoreboard;

constexpr uint64_t kSeed = 30914;

struct DriftCase {
  sim::SimOutput sim;
  RobotMap own, peer;
};

DriftCase load_case(const DescriptorBackend& backend) {
  sim::SimConfig c = pair_config(0.01, sim::PathMode::Overlap, 120);
  c.seed = kSeed;
  DriftCase d{sim::simulate(c), {}, {}};
  d.own = sim_robot(d.sim, 0, backend);
  d.peer = sim_robot(d.sim, 1, backend);
  return d;
}

TEST(MergeDrift, ABlurredSurfaceIsNoWrongPlace) {
  const auto backend = make_descriptor_backend({});
  const DriftCase d = load_case(*backend);
  MergeConfig config;
  ASSERT_GT(config.verify.blurred_surface_bend_share, 0.0) << "on by default";
  const MergeOutcome m = merge_robot_maps(d.own, d.peer, *backend, config);
  ASSERT_EQ(m.status, MergeStatus::Merged) << describe(m.decision);
  const Hypothesis& accepted = m.hypotheses[static_cast<size_t>(m.decision.accepted)];
  const CheckResult& surface = accepted.verdict[Check::surface_rms];
  EXPECT_FALSE(surface.passed);
  EXPECT_EQ(surface.waiver, Waiver::blurred_surface);
  EXPECT_LE(accepted.quality.surface_bend_m, config.verify.blurred_surface_bend_share * accepted.quality.surface_rms_m);
  // Right where the spheres are: against the truth at the matched keyframes.
  const Pose local = local_truth(d.sim, 0, m.match.own_keyframe, 1, m.match.peer_keyframe);
  const Eigen::Vector3d at = accepted.peer_position;
  EXPECT_LE((local * at - m.T_own_peer * at).norm(), 0.25);
  EXPECT_LE(rotation_error_deg(local, m.T_own_peer), 2.0);
}

TEST(MergeDrift, WithoutTheWaiverTheBlurredMapsDoNotMerge) {
  const auto backend = make_descriptor_backend({});
  const DriftCase d = load_case(*backend);
  MergeConfig config;
  config.verify.blurred_surface_bend_share = 0.0;
  const MergeOutcome m = merge_robot_maps(d.own, d.peer, *backend, config);
  EXPECT_EQ(m.status, MergeStatus::NoOverlap) << describe(m.decision);
  for (const Hypothesis& h : m.hypotheses) EXPECT_NE(h.verdict[Check::surface_rms].waiver, Waiver::blurred_surface);
}

}  // namespace
}  // namespace frame
