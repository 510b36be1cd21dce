// The merge on simulated robots with exact ground truth and different sensors:
// T_e <= 0.10 m and R_e <= 0.5 deg (no drift), for a 180 deg initial yaw difference,
// for trajectories that share no point but see the same place, recursively over four
// robots; and "no overlap" for robots that never see the same place.
#include "core/pipeline/offline.hpp"
#include "sim/simulate.hpp"
#include "test_util.hpp"

#include <algorithm>
#include <iostream>
#include <map>
#include <set>

namespace frame {
namespace {

// Robot r's side after its first n keyframes (all of them by default): what a daemon holds
// while the robot explores.
RobotMap robot_map(const sim::SimOutput& s, size_t r, const DescriptorBackend& backend, size_t n = SIZE_MAX) {
  const sim::SimRobot& robot = s.robots[r];
  const std::vector<Pose> poses(robot.poses.begin(), robot.poses.begin() + std::min(n, robot.poses.size()));
  const SensorInfo sensor = robot.lidar.sensor_info();
  return build_robot_map([&](size_t k) { return robot.scans[k].points; }, poses, sensor, backend, {});
}

// M_own ∪ T M_peer as one robot side: the recursive merge of the paper.
RobotMap merged(const RobotMap& own, const RobotMap& peer, const Pose& T_own_peer) {
  RobotMap m = own;
  const RobotMap moved = transform_robot_map(peer, T_own_peer);
  int next = own.keyframes.empty() ? 0 : own.keyframes.back().keyframe + 1;
  for (auto kf : moved.keyframes) {
    kf.keyframe = next++;
    m.keyframes.push_back(kf);
  }
  m.map.insert(moved.map.points());
  return m;
}

// Never a wrong merge: a merge must be within the tolerance; "no overlap" is reported.
void expect_not_wrong(const MergeOutcome& m, const Pose& truth, const std::string& what) {
  if (m.status != MergeStatus::Merged) {
    std::cout << what << ": no overlap (" << describe(m.decision) << ") -- issue #3 target not met here\n";
    return;
  }
  const double te = translation_error(truth, m.T_own_peer), re = rotation_error_deg(truth, m.T_own_peer);
  std::cout << what << ": T_e " << te << " m, R_e " << re << " deg (" << describe(m.decision) << ")\n";
  EXPECT_LE(te, 0.10) << what;
  EXPECT_LE(re, 0.5) << what;
}

void expect_recovers(const MergeOutcome& m, const Pose& truth, const std::string& what) {
  ASSERT_EQ(m.status, MergeStatus::Merged) << what << ": " << describe(m.decision);
  const double te = translation_error(truth, m.T_own_peer), re = rotation_error_deg(truth, m.T_own_peer);
  std::cout << what << ": T_e " << te << " m, R_e " << re << " deg, " << m.timing.total_ms << " ms, match "
            << m.match.own_keyframe << "/" << m.match.peer_keyframe << " (" << describe(m.decision) << ")\n";
  EXPECT_LE(te, 0.10) << what;
  EXPECT_LE(re, 0.5) << what;
}

sim::SimConfig base(uint64_t seed, int robots, std::vector<std::string> sensors) {
  sim::SimConfig c;
  c.seed = seed;
  c.robots = robots;
  c.sensors = std::move(sensors);
  c.keyframes = 120;
  return c;
}

// Two robots with different LiDARs whose paths share 40%, the second driving the shared
// stretch the other way: about 180 deg between their frames.
struct OppositePair {
  std::unique_ptr<DescriptorBackend> backend;
  RobotMap a, b;
  Pose truth;  // b's frame into a's
};

OppositePair opposite_pair() {
  sim::SimConfig c = base(11, 2, {"vlp16", "os1-64"});
  c.opposite = true;
  c.overlap = 0.4;
  const sim::SimOutput s = sim::simulate(c);
  OppositePair p{make_descriptor_backend({}), {}, {}, sim::ground_truth_between(s, 0, 1)};
  p.a = robot_map(s, 0, *p.backend);
  p.b = robot_map(s, 1, *p.backend);
  return p;
}

TEST(MergeSim, OppositeHeadingsDifferentSensors) {
  const OppositePair p = opposite_pair();
  expect_recovers(merge_robot_maps(p.a, p.b, *p.backend, {}), p.truth, "opposite");
}

// Candidates share peer keyframes (here several pair one peer keyframe with different own
// ones): a sphere crosses the network once a merge, however many fits use it.
TEST(MergeSim, EachPeerSphereIsRequestedOnce) {
  const OppositePair p = opposite_pair();
  const RobotMap& b = p.b;
  std::map<std::pair<int, double>, int> asked;
  const SphereRequest request = [&](int keyframe, double r) -> std::optional<Cloud> {
    ++asked[{keyframe, r}];
    return b.map.sphere(b.keyframes.at(keyframe).T_map_sensor.translation(), r);
  };
  const MergeOutcome m = merge_maps(p.a, b.keyframes, request, *p.backend, {});
  std::set<int> peer_keyframes;
  for (const Hypothesis& h : m.hypotheses) peer_keyframes.insert(h.peer_keyframe);
  ASSERT_LT(peer_keyframes.size(), m.hypotheses.size()) << "no two fits shared a peer keyframe: nothing tested";
  for (const auto& [key, n] : asked) EXPECT_EQ(n, 1) << "peer keyframe " << key.first << ", r " << key.second;
}

// The refinement's finest fit takes every other voxel of the peer's 25 m sphere as its
// source (thins_refinement_source): about half its points, and the merge as accurate.
TEST(MergeSim, TheFinestRefinementFitTakesHalfThePeerPoints) {
  const OppositePair p = opposite_pair();
  const MergeOutcome m = merge_robot_maps(p.a, p.b, *p.backend, {});
  expect_recovers(m, p.truth, "opposite, refined");
  ASSERT_EQ(m.refinement.fits, 3);
  ASSERT_GT(m.refinement.finest_peer_points, 1000u);
  const double kept = static_cast<double>(m.refinement.finest_source_points) / m.refinement.finest_peer_points;
  EXPECT_GT(kept, 0.4);
  EXPECT_LT(kept, 0.6);
}

TEST(MergeSim, NoSharedTrajectoryPointButSamePlace) {
  sim::SimConfig c = base(12, 2, {"vlp16-hires", "os0-128"});
  c.mode = sim::PathMode::Parallel;
  c.keyframes = 60;
  const sim::SimOutput s = sim::simulate(c);
  EXPECT_GT(sim::trajectory_distance(s, 0, 1), 1.0) << "the trajectories must not share a point";
  const auto backend = make_descriptor_backend({});
  const RobotMap a = robot_map(s, 0, *backend), b = robot_map(s, 1, *backend);
  expect_recovers(merge_robot_maps(a, b, *backend, {}), sim::ground_truth_between(s, 0, 1), "parallel");
}

TEST(MergeSim, RecursiveOverFourRobots) {
  sim::SimConfig c = base(13, 4, {"vlp16", "vlp16-hires", "os1-64", "os0-128"});
  c.overlap = 0.4;
  const sim::SimOutput s = sim::simulate(c);
  const auto backend = make_descriptor_backend({});
  RobotMap m = robot_map(s, 0, *backend);
  for (size_t r = 1; r < 4; ++r) {
    const RobotMap peer = robot_map(s, r, *backend);
    const MergeOutcome out = merge_robot_maps(m, peer, *backend, {});
    const std::string what = "M1..M" + std::to_string(r) + " with M" + std::to_string(r + 1);
    // The last step joins the aerial os0-128 robot (1-3 m up, +-45 deg): its q matched the
    // ground robots' only once the descriptor dropped floor and ceiling returns.
    expect_recovers(out, sim::ground_truth_between(s, 0, r), what);
    if (::testing::Test::HasFatalFailure()) return;
    m = merged(m, peer, out.T_own_peer);
  }
}

// Every ordered pair of robots, every own/peer prefix: a merge, when published, must be
// right. Returns the merges published right, and how many of them joined the whole runs.
struct Sweep { int merges = 0, right = 0, whole_runs = 0; };
Sweep sweep_prefixes(const sim::SimOutput& s, const std::vector<size_t>& prefixes) {
  const auto backend = make_descriptor_backend({});
  const size_t n = s.robots.size();
  std::vector<std::vector<RobotMap>> maps(n);
  for (size_t r = 0; r < n; ++r)
    for (size_t k : prefixes) maps[r].push_back(robot_map(s, r, *backend, k));
  Sweep out;
  for (size_t own = 0; own < n; ++own)
    for (size_t peer = 0; peer < n; ++peer) {
      if (own == peer) continue;
      const Pose truth = sim::ground_truth_between(s, own, peer);
      for (size_t i = 0; i < prefixes.size(); ++i)
        for (size_t j = 0; j < prefixes.size(); ++j) {
          const MergeOutcome m = merge_robot_maps(maps[own][i], maps[peer][j], *backend, {});
          ++out.merges;
          if (m.status != MergeStatus::Merged) continue;
          const double te = translation_error(truth, m.T_own_peer), re = rotation_error_deg(truth, m.T_own_peer);
          const std::string what = "robot" + std::to_string(own + 1) + "[0," + std::to_string(prefixes[i]) +
                                   ") <- robot" + std::to_string(peer + 1) + "[0," + std::to_string(prefixes[j]) + ")";
          EXPECT_LE(te, 0.10) << what << " is a wrong merge (" << describe(m.decision) << ")";
          EXPECT_LE(re, 0.5) << what << " is a wrong merge (" << describe(m.decision) << ")";
          const bool right = te <= 0.10 && re <= 0.5;
          out.right += right;
          out.whole_runs += right && i + 1 == prefixes.size() && j + 1 == prefixes.size();
        }
    }
  return out;
}

// The swarm test's world (tests/test_daemon_swarm.cpp): the mine's run of identical
// cross-cuts, three robots with different LiDARs. A daemon merges whatever part of both
// runs it holds, so every own/peer prefix pair is tried (150 merges). Before verification
// checked the surface fit, 34 of 101 such merges were wrong (off by 30-150 m, often
// 180 deg: candidates shifted by one cross-cut agreed). A merge must be right; "no
// overlap" is the safe answer. The whole runs overlap (40% of each path is shared with
// the next robot's) and most of them must merge.
TEST(MergeSim, LookAlikeCrossCutsNeverMergeWrong) {
  sim::SimConfig c = base(13, 3, {"vlp16", "os1-64", "vlp16-hires"});
  c.overlap = 0.4;
  const Sweep sw = sweep_prefixes(sim::simulate(c), {20, 40, 60, 80, 120});
  std::cout << sw.merges << " merges of prefixes: " << sw.right << " merged right, " << sw.whole_runs
            << "/6 whole-run pairs merged\n";
  EXPECT_GE(sw.whole_runs, 4) << "safe, but the whole runs overlap and should merge";
}

// The corridor grid: junctions alike every way (90 deg turns) and every period. These two
// seeds published wrong merges (a 90 deg turn backed 2 vs 1; grid shifts confirmed on
// predicted spheres) until the path check and the 2x-rival rule; now none, and few right.
TEST(MergeSim, CorridorGridPrefixesNeverMergeWrong) {
  for (uint64_t seed : {5, 21}) {
    sim::SimConfig c = base(seed, 3, {"vlp16", "os1-64", "vlp16-hires"});
    c.world.type = sim::WorldType::Corridors;
    c.overlap = 0.4;
    const Sweep sw = sweep_prefixes(sim::simulate(c), {20, 60, 100});
    std::cout << "corridors seed " << seed << ": " << sw.merges << " merges of prefixes, " << sw.right
              << " merged right\n";
  }
}

// Long, smooth, self-similar corridors: their junctions look alike and their walls have no
// roughness to tell them apart. This build publishes no wrong T12 there (it once did: a
// 108 m shift along the grid, at the edge of the conditioning threshold); it does not
// merge them either, which the output says.
TEST(MergeSim, SelfSimilarCorridorsNeverMergeWrong) {
  sim::SimConfig c = base(13, 2, {"vlp16", "os1-64"});
  c.world.type = sim::WorldType::Corridors;
  c.overlap = 0.4;
  const sim::SimOutput s = sim::simulate(c);
  const auto backend = make_descriptor_backend({});
  const RobotMap a = robot_map(s, 0, *backend), b = robot_map(s, 1, *backend);
  expect_not_wrong(merge_robot_maps(a, b, *backend, {}), sim::ground_truth_between(s, 0, 1), "corridors 1 <- 2");
  expect_not_wrong(merge_robot_maps(b, a, *backend, {}), sim::ground_truth_between(s, 1, 0), "corridors 2 <- 1");
}

TEST(MergeSim, RobotsThatNeverSeeTheSamePlace) {
  sim::SimConfig c = base(14, 2, {"vlp16", "os1-64"});
  c.mode = sim::PathMode::Disjoint;
  c.keyframes = 80;
  const sim::SimOutput s = sim::simulate(c);
  const auto backend = make_descriptor_backend({});
  const RobotMap a = robot_map(s, 0, *backend), b = robot_map(s, 1, *backend);
  const MergeOutcome m = merge_robot_maps(a, b, *backend, {});
  EXPECT_EQ(m.status, MergeStatus::NoOverlap)
      << "published a transform with T_e " << translation_error(sim::ground_truth_between(s, 0, 1), m.T_own_peer);
  std::cout << "disjoint: " << describe(m.decision) << "\n";
}

}  // namespace
}  // namespace frame
