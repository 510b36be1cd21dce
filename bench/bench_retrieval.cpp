// Place retrieval, measured on its own (no registration): for the scoreboard's groups
// (bench/scoreboard.hpp, same splits and seeds), how often the candidates that the merge
// would refine (core/candidates) hold a pair of keyframes of the same place, and how often a
// peer keyframe's nearest own q belong to its place.
//
//   OMP_WAIT_POLICY=passive nice build/bench/bench_retrieval [--cases 20] [--seed 20261215]
//       [--groups balm-same,balm-own16,balm-peer16,balm-far,gallery,drift-0.5%] [--verbose] [--dump] [--oracle | --oracle-yaws N] [--stages]
//       [--neighbors-per-query K]
//
// Per group:
//   cases_found   cases whose candidates (max_candidates, spread) hold a right place pair
//                 (the truth puts their keyframes within place_radius(): 5 m, or 2 m past
//                 the nearest cross-robot pair where that is farther): the scoreboard's
//                 "place" column, without the fits;
//   rank          median over the cases of the rank of the first right pair among all
//                 peer-query pairs sorted by q distance (before spreading);
//   query@1/@3    over the peer keyframes with an own keyframe within 5 m, the rate at which
//                 the nearest (3 nearest) own q include one within 5 m;
//   d_right/d_med the median q distance of the nearest right pair over the median q distance
//                 of all pairs (a descriptor that tells places apart has it well below 1).
// --dump prints, per case, the nearest pair in the world and the right pair nearest in q:
// each q block's distance against its median over all pairs, and what the two levelled
// bands hold (the diagnosis of a group whose right pairs rank low).
// --oracle (simulator groups) runs the merge with the nearest cross-robot pair and its true
// yaw handed to it as the best candidate (oracle_merge): what retrieval and yaw could gain;
// --oracle-yaws N hands it the pair only, the yaw then comes from N of w's peaks.
// --stages (balm groups) follows every candidate of the right place through the merge's
// stages (yaw peaks, offset search, basin fit, fine fit; see stage_case()).
// Not a Google Benchmark: it measures quality, not time.
#include "bench/data_dir.hpp"
#include "bench/scoreboard.hpp"
#include "core/candidates/candidates.hpp"
#include "core/index/place_index.hpp"
#include "core/registration/basin.hpp"
#include "core/registration/coarse.hpp"
#include "core/scan/range_image.hpp"
#include "core/submap/voxel.hpp"

#include <array>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <iostream>
#include <set>
#include <sstream>

using namespace frame;
using namespace frame::scoreboard;

namespace {

struct Side {
  std::vector<KeyframeDescriptor> kf;   // in the robot's own frame (only for spreading)
  std::vector<Eigen::Vector3d> world;   // true positions, one world frame for both sides
  std::vector<double> world_yaw;        // true heading of each keyframe's levelled frame (rad)
  const std::vector<sim::SimScan>* scans = nullptr;  // simulator sides only (--dump)
  std::shared_ptr<VoxelMap> world_map;  // the robot's map in the world frame (simulator, --dump)
};

// Surface the two robots share, from the truth: the fraction of the peer's map points
// within kSphereM of its keyframe p that lie within kSharedM of the own map's points within
// kSphereM of its keyframe o (the merge's spheres, core/pipeline/merge.hpp SphereConfig::r).
constexpr double kSphereM = 10.0;
constexpr float kSharedM = 0.3f;
double shared_fraction(const Side& own, int o, const Side& peer, int p) {
  VoxelMap own_sphere(0.1);
  own_sphere.insert(own.world_map->sphere(own.world[o], kSphereM));
  const Cloud ps = peer.world_map->sphere(peer.world[p], kSphereM);
  size_t hit = 0;
  for (const auto& q : ps) hit += own_sphere.occupied_near(q, kSharedM);
  return ps.empty() ? 0.0 : static_cast<double>(hit) / ps.size();
}

// q's blocks (core/descriptor/fourier.cpp): near quantiles, mid quantiles, rings, D2.
constexpr int kQBlocks = 4, kQBlock = 16;
const char* const kQBlockNames[kQBlocks] = {"near", "mid", "ring", "d2"};

std::array<float, kQBlocks> block_distances(const Descriptor& a, const Descriptor& b) {
  std::array<float, kQBlocks> d{};
  for (int k = 0; k < kQBlocks; ++k) {
    for (int i = k * kQBlock; i < (k + 1) * kQBlock && i < static_cast<int>(a.q.size()); ++i)
      d[k] += std::pow(a.q[i] - b.q[i], 2.0f);
    d[k] = std::sqrt(d[k]);
  }
  return d;
}

// --dump: what a keyframe's levelled band holds, in world azimuth (both sides of a pair
// then read alike): the fraction of band cells and of sectors with a return, and the
// nearest horizontal distance every 15 deg ('.' = nothing in those sectors).
void dump_band(const char* tag, const Side& side, int k) {
  if (!side.scans) return;
  const RangeImageConfig rc;
  const RangeImage img =
      drop_floor_and_ceiling(project_band((*side.scans)[k].points, leveling_rotation(side.kf[k].T_map_sensor), rc));
  int cells = 0, sectors = 0;
  std::vector<float> near(img.sectors, 0.0f);
  for (int s = 0; s < img.sectors; ++s) {
    bool any = false;
    for (int r = 0; r < img.rows; ++r)
      if (const float v = img.at(r, s); v > 0.0f) {
        ++cells, any = true;
        near[s] = near[s] > 0.0f ? std::min(near[s], v) : v;
      }
    sectors += any;
  }
  constexpr int kCoarse = 24;
  const int shift = static_cast<int>(std::lround(side.world_yaw[k] / (2.0 * M_PI) * img.sectors));
  std::string prof;
  for (int c = 0; c < kCoarse; ++c) {
    float m = 0.0f;
    for (int j = 0; j < img.sectors / kCoarse; ++j) {
      const int s = ((c * img.sectors / kCoarse + j - shift) % img.sectors + img.sectors) % img.sectors;
      if (near[s] > 0.0f) m = m > 0.0f ? std::min(m, near[s]) : near[s];
    }
    char buf[16];
    if (m > 0.0f) std::snprintf(buf, sizeof buf, "%5.1f", m);
    else std::snprintf(buf, sizeof buf, "    .");
    prof += buf;
  }
  const Eigen::Vector3d t = side.world[k];
  std::printf("    %s kf %3d at (%6.1f %6.1f %5.1f) cells %4.0f%% sectors %4.0f%% near/15deg:%s\n", tag, k, t.x(), t.y(), t.z(),
              100.0 * cells / (img.rows * img.sectors), 100.0 * sectors / img.sectors, prof.c_str());
}

void dump_pair(const char* what, const Side& own, int o, const Side& peer, int p, double d, double d_med,
               const std::array<float, kQBlocks>& med_blocks, const DescriptorBackend& backend) {
  const auto b = block_distances(own.kf[o].d, peer.kf[p].d);
  std::printf("  %s: own %d peer %d, %.1f m apart, q distance %.3f (median %.3f), blocks", what, o, p,
              (own.world[o] - peer.world[p]).norm(), d, d_med);
  for (int k = 0; k < kQBlocks; ++k) std::printf(" %s %.3f/%.3f", kQBlockNames[k], b[k], med_blocks[k]);
  std::printf(" (pair/median)\n");
  dump_band("own ", own, o);
  dump_band("peer", peer, p);
  if (own.world_map && peer.world_map) std::printf("    shared surface (truth): %.0f%% of the peer sphere\n", 100.0 * shared_fraction(own, o, peer, p));
  // The yaws T0 would start from against the truth, p_own = Rz(dtheta) p_peer: w's best
  // peaks, the merge's CandidateConfig::yaw_hypotheses first.
  constexpr int kDumpYawPeaks = 4;
  const double truth = std::remainder(peer.world_yaw[p] - own.world_yaw[o], 2.0 * M_PI) * 180.0 / M_PI;
  std::printf("    yaw: truth %.1f deg, w peaks", truth);
  for (const YawEstimate& y : backend.estimate_yaws(own.kf[o].d, peer.kf[p].d, kDumpYawPeaks))
    std::printf(" %.1f (off %.1f)", y.yaw_rad * 180.0 / M_PI, std::abs(std::remainder(y.yaw_rad * 180.0 / M_PI - truth, 360.0)));
  std::printf("\n");
}

struct Tally {
  std::string name;
  int cases = 0, found = 0, queries = 0, hit1 = 0, hit3 = 0;
  std::vector<double> ranks, ratios;
  void print() const {
    const auto med = [](const std::vector<double>& v) { return bench::median(v); };
    std::printf("%-12s cases_found %2d/%2d  rank median %6.0f  query@1 %5.1f%% query@3 %5.1f%% (%4d)  d_right/d_med %.3f\n",
                name.c_str(), found, cases, med(ranks), queries ? 100.0 * hit1 / queries : 0.0,
                queries ? 100.0 * hit3 / queries : 0.0, queries, med(ratios));
    std::fflush(stdout);
  }
};

void score_case(Tally& t, const Side& own, const Side& peer, const CandidateConfig& cc, bool verbose, bool dump,
                const DescriptorBackend& backend, const std::string& label) {
  const PlaceIndex index(own.kf);
  // The gallery's robots never come within kPlaceM: there, a right pair is one near the
  // nearest cross-robot pair (the gallery's end and the junction it looks into).
  double nearest = INFINITY;
  for (const auto& a : own.world)
    for (const auto& b : peer.world) nearest = std::min(nearest, (a - b).norm());
  const double place_m = place_radius(nearest);
  auto right = [&](int o, int p) { return (own.world[o] - peer.world[p]).norm() <= place_m; };
  const std::vector<Candidate> cands = find_candidates(index, own.kf, peer.kf, cc);
  bool found = false;
  for (const Candidate& c : cands) found = found || right(c.own, c.peer);
  ++t.cases;
  t.found += found;
  // All pairs by q distance: rank of the first right one, and the distance ratio.
  std::vector<std::pair<float, bool>> all;
  for (size_t p = 0; p < peer.kf.size(); ++p)
    for (size_t o = 0; o < own.kf.size(); ++o) {
      float d = 0;
      for (size_t i = 0; i < own.kf[o].d.q.size(); ++i) d += std::pow(own.kf[o].d.q[i] - peer.kf[p].d.q[i], 2.0f);
      all.emplace_back(std::sqrt(d), right(static_cast<int>(o), static_cast<int>(p)));
    }
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  double rank = NAN, d_right = NAN;
  for (size_t i = 0; i < all.size(); ++i)
    if (all[i].second) {
      rank = static_cast<double>(i);
      d_right = all[i].first;
      break;
    }
  if (!std::isnan(rank)) t.ranks.push_back(rank), t.ratios.push_back(d_right / all[all.size() / 2].first);
  for (size_t p = 0; p < peer.kf.size(); ++p) {
    bool reachable = false;
    for (size_t o = 0; o < own.kf.size(); ++o) reachable = reachable || right(static_cast<int>(o), static_cast<int>(p));
    if (!reachable) continue;
    ++t.queries;
    const auto nn = index.knn(peer.kf[p].d.q, 3);
    for (size_t r = 0; r < nn.size(); ++r)
      if (right(nn[r].index, static_cast<int>(p))) {
        t.hit1 += r == 0;
        ++t.hit3;
        break;
      }
  }
  if (dump && !std::isnan(rank)) {
    // The median of each q block's distance over all pairs, the nearest pair in the world,
    // and the right pair nearest in q.
    std::array<std::vector<float>, kQBlocks> blocks;
    int best_o = 0, best_p = 0, right_o = -1, right_p = -1;
    float right_d = INFINITY;
    double nearest_d = INFINITY;
    for (size_t p = 0; p < peer.kf.size(); ++p)
      for (size_t o = 0; o < own.kf.size(); ++o) {
        const auto b = block_distances(own.kf[o].d, peer.kf[p].d);
        for (int k = 0; k < kQBlocks; ++k) blocks[k].push_back(b[k]);
        const double w = (own.world[o] - peer.world[p]).norm();
        if (w < nearest_d) nearest_d = w, best_o = static_cast<int>(o), best_p = static_cast<int>(p);
        float d = 0;
        for (size_t i = 0; i < own.kf[o].d.q.size(); ++i) d += std::pow(own.kf[o].d.q[i] - peer.kf[p].d.q[i], 2.0f);
        if (right(static_cast<int>(o), static_cast<int>(p)) && std::sqrt(d) < right_d)
          right_d = std::sqrt(d), right_o = static_cast<int>(o), right_p = static_cast<int>(p);
      }
    std::array<float, kQBlocks> med{};
    for (int k = 0; k < kQBlocks; ++k) {
      std::nth_element(blocks[k].begin(), blocks[k].begin() + blocks[k].size() / 2, blocks[k].end());
      med[k] = blocks[k][blocks[k].size() / 2];
    }
    std::printf("  %s %s\n", t.name.c_str(), label.c_str());
    float dn = 0;
    for (size_t i = 0; i < own.kf[best_o].d.q.size(); ++i) dn += std::pow(own.kf[best_o].d.q[i] - peer.kf[best_p].d.q[i], 2.0f);
    dump_pair("nearest pair", own, best_o, peer, best_p, std::sqrt(dn), all[all.size() / 2].first, med, backend);
    dump_pair("right pair nearest in q", own, right_o, peer, right_p, right_d, all[all.size() / 2].first, med, backend);
    if (own.world_map && peer.world_map) {
      // The pair sharing the most surface, among the pairs within 2 kSphereM (every
      // kSharedStride-th keyframe of each side: a sphere cut a pair).
      double best = 0.0;
      int bo = -1, bp = -1;
      // From the last peer keyframe down: the gallery's end is always among them.
      constexpr int kSharedStride = 6;
      for (int p = static_cast<int>(peer.kf.size()) - 1; p >= 0; p -= kSharedStride)
        for (int o = 0; o < static_cast<int>(own.kf.size()); o += kSharedStride)
          if ((own.world[o] - peer.world[p]).norm() < 2.0 * kSphereM)
            if (const double f = shared_fraction(own, o, peer, p); f > best) best = f, bo = o, bp = p;
      std::printf("  most shared surface (every sixth keyframe): own %d peer %d, %.1f m apart, %.0f%% of the peer sphere\n", bo,
                  bp, bo >= 0 ? (own.world[bo] - peer.world[bp]).norm() : NAN, 100.0 * best);
    }
  }
  if (verbose && dump) {
    // Where the two paths come near: each peer keyframe within 2 kSphereM of the own path,
    // with its nearest own keyframe and their distance.
    std::printf("    contact (peer kf:own kf:m):");
    for (size_t p = 0; p < peer.world.size(); ++p) {
      int bo = -1;
      double bd = INFINITY;
      for (size_t o = 0; o < own.world.size(); ++o)
        if (const double d = (own.world[o] - peer.world[p]).norm(); d < bd) bd = d, bo = static_cast<int>(o);
      if (bd < 2.0 * kSphereM) std::printf(" %zu:%d:%.1f", p, bo, bd);
    }
    std::printf("\n");
  }
  if (verbose && dump) {
    // The right pairs nearest in q (up to kRightListed), with their rank among all pairs.
    constexpr size_t kRightListed = 12;
    std::vector<std::tuple<float, int, int>> pairs;
    for (size_t p = 0; p < peer.kf.size(); ++p)
      for (size_t o = 0; o < own.kf.size(); ++o) {
        float d = 0;
        for (size_t i = 0; i < own.kf[o].d.q.size(); ++i) d += std::pow(own.kf[o].d.q[i] - peer.kf[p].d.q[i], 2.0f);
        pairs.emplace_back(std::sqrt(d), static_cast<int>(o), static_cast<int>(p));
      }
    std::sort(pairs.begin(), pairs.end());
    std::printf("    right pairs (rank:own:peer:d_q:m):");
    size_t listed = 0;
    for (size_t r = 0; r < pairs.size() && listed < kRightListed; ++r)
      if (const auto [d, o, p] = pairs[r]; right(o, p))
        ++listed, std::printf(" %zu:%d:%d:%.3f:%.1f", r, o, p, d, (own.world[o] - peer.world[p]).norm());
    std::printf("\n");
  }
  if (verbose && dump)
    for (const Candidate& c : cands)
      std::printf("    candidate own %d peer %d d_q %.3f: %.1f m apart (truth)%s\n", c.own, c.peer, c.distance,
                  (own.world[c.own] - peer.world[c.peer]).norm(), right(c.own, c.peer) ? " RIGHT PLACE" : "");
  if (verbose)
    std::printf("  %s %s: %s, first right pair (<= %.1f m) at rank %.0f of %zu (d %.3f, median %.3f)\n", t.name.c_str(),
                label.c_str(), found ? "found" : "NOT FOUND", place_m, rank, all.size(), d_right, all[all.size() / 2].first);
}

Side balm_side(const BalmData& b, const std::vector<size_t>& ids, bool thin) {
  Side s;
  for (size_t k : ids) {
    s.kf.push_back({static_cast<int>(k), b.poses[k], thin ? b.d16[k] : b.d64[k]});
    s.world.push_back(b.poses[k].translation());
    s.world_yaw.push_back(std::atan2(b.poses[k].linear()(1, 0), b.poses[k].linear()(0, 0)));
  }
  return s;
}

Side sim_side(const sim::SimOutput& s, size_t r, const DescriptorBackend& backend, bool dump) {
  const sim::SimRobot& robot = s.robots[r];
  Side side;
  side.kf.resize(robot.poses.size());
  const SensorInfo sensor = robot.lidar.sensor_info();
#pragma omp parallel for schedule(dynamic)
  for (size_t k = 0; k < robot.poses.size(); ++k)
    side.kf[k] = {static_cast<int>(k), robot.poses[k], backend.compute(robot.scans[k].points, robot.poses[k], sensor)};
  for (size_t k = 0; k < robot.poses.size(); ++k) {
    const Pose T = robot.T_world_sensor(k);
    side.world.push_back(T.translation());
    // The descriptor's frame levels the keyframe's own map pose (its drift included).
    const Pose L = robot.T_world_robot * leveled_frame(robot.poses[k]);
    side.world_yaw.push_back(std::atan2(L.linear()(1, 0), L.linear()(0, 0)));
  }
  side.scans = &robot.scans;
  if (dump) {
    side.world_map = std::make_shared<VoxelMap>(0.1);
    for (size_t k = 0; k < robot.poses.size(); ++k) side.world_map->insert(robot.scans[k].points, robot.T_world_sensor(k));
  }
  return side;
}

// --oracle: the merge engine on a simulator pair given what retrieval and w's yaw would have
// to supply: own keyframe o's descriptor replaced by peer keyframe p's, its w turned by the
// true yaw, so that (o, p) is the first candidate with the true yaw. Everything else (the
// other candidates, offset search, GICP, verification) is the merge's own. It says whether
// a right pair and its yaw would be enough.
// With yaw_hypotheses > 0 only q is the oracle's: o keeps its own w, and the merge tries
// that many of w's yaw peaks.
void oracle_merge(const sim::SimOutput& s, const DescriptorBackend& backend, int o, int p, int yaw_hypotheses,
                  const std::string& label, int& right, int& wrong) {
  RobotMap own = sim_robot(s, 0, backend), peer = sim_robot(s, 1, backend);
  const Pose truth = sim::ground_truth_between(s, 0, 1);
  // p_own_leveled = Rz(dtheta) p_peer_leveled between the two keyframes' levelled frames.
  const Pose rel = leveled_frame(own.keyframes[o].T_map_sensor).inverse() * truth * leveled_frame(peer.keyframes[p].T_map_sensor);
  const double dtheta = std::atan2(rel.linear()(1, 0), rel.linear()(0, 0));
  Descriptor d = peer.keyframes[p].d;
  const int n = static_cast<int>(d.w.size() / 2);
  const int shift = static_cast<int>(std::lround(dtheta / (2.0 * M_PI) * n));
  for (int ch = 0; ch < 2; ++ch)
    for (int i = 0; i < n; ++i) d.w[ch * n + i] = peer.keyframes[p].d.w[ch * n + ((i - shift) % n + n) % n];
  if (yaw_hypotheses > 0) d.w = own.keyframes[o].d.w;
  own.keyframes[o].d = d;
  MergeConfig mc;
  if (yaw_hypotheses > 0) mc.candidates.yaw_hypotheses = yaw_hypotheses;
  const MergeOutcome m = merge_robot_maps(own, peer, backend, mc);
  CaseResult cr;
  cr.label = label;
  judge(cr, m, truth, 0.10, 0.5);
  for (const std::string& h : cr.hypotheses) std::printf("    %s\n", h.c_str());
  std::printf("  oracle%s %s (own %d peer %d, true yaw %.1f deg): %s T_e %.3f m R_e %.2f deg%s%s (%s)\n",
              yaw_hypotheses > 0 ? " (q only)" : "", label.c_str(), o, p,
              dtheta * 180.0 / M_PI, m.status == MergeStatus::Merged ? "merged" : "no_overlap", cr.te, cr.re,
              cr.right ? " RIGHT" : "", cr.wrong ? " WRONG" : "", cr.reason.c_str());
  right += cr.right, wrong += cr.wrong;
  std::fflush(stdout);
}

// --stages (balm groups): where a candidate of the right place loses its fit, stage by
// stage, with the merge's own pieces (core/pipeline/merge.cpp refine_candidate): the true
// yaw against w's peaks, then from each peak's T0 (and from the true yaw's) the offset
// search, the basin fit and the fine fit, each as its error at the peer keyframe (where
// the data is) and at the peer map's origin (the scoreboard's error).
struct StageTally {
  int pairs = 0;             // candidates of the right place
  int yaw_near[2] = {0, 0};  // a peak within kYawNearDeg: among the merge's peaks, among kStagePeaks
  int coarse_near = 0;       // an offset search of the merge's peaks within kStartNearM locally
  int t0_near = 0;           // a merge peak's T0 within kStartNearM locally
  // A fine fit of the merge's peaks at the right place (kSphereRightM / kSphereRightDeg at
  // the peer keyframe: the refinement on larger spheres then pins the rotation), and of
  // those, one conditioned as verification wants (VerifyConfig::min_eigenvalue).
  int fine_right = 0, fine_right_conditioned = 0;
  int fine_right_truth_yaw = 0;  // the same from the true yaw
  int fine_right_from_t0 = 0;    // from T0 itself (no offset search)
};
constexpr int kStagePeaks = 4;
constexpr double kYawNearDeg = 5.0;
constexpr double kStartNearM = 1.0;
constexpr double kSphereRightM = 0.3, kSphereRightDeg = 1.0;

void stage_case(StageTally& t, const BalmData& b, const BalmSplit& s, const DescriptorBackend& backend) {
  const auto [own, peer, truth] = balm_case(b, s);
  const MergeConfig mc;
  const PlaceIndex index(own.keyframes);
  const std::vector<Candidate> cands = find_candidates(index, own.keyframes, peer.keyframes, mc.candidates);
  // As score_case(): where the nearest cross-robot keyframes are farther apart than
  // kPlaceM (balm-far), a right pair is one near that distance.
  const double place_m = place_radius(nearest_between(b, s.own, s.peer));
  std::printf("  %s\n", s.label.c_str());
  for (size_t c = 0; c < cands.size(); ++c) {
    const KeyframeDescriptor& ko = own.keyframes[cands[c].own];
    const KeyframeDescriptor& kp = peer.keyframes[cands[c].peer];
    const Eigen::Vector3d at = kp.T_map_sensor.translation();
    const double apart = (truth * at - ko.T_map_sensor.translation()).norm();
    if (apart > place_m) continue;
    ++t.pairs;
    const Pose rel = leveled_frame(ko.T_map_sensor).inverse() * truth * leveled_frame(kp.T_map_sensor);
    const double yaw_true = std::atan2(rel.linear()(1, 0), rel.linear()(0, 0)) * 180.0 / M_PI;
    const Cloud os = voxel_downsample(own.map.sphere(ko.T_map_sensor.translation(), mc.sphere.r), mc.sphere.voxel_m);
    const Cloud ps = voxel_downsample(peer.map.sphere(at, mc.sphere.r), mc.sphere.voxel_m);
    const GicpCloudPtr og = prepare_gicp_cloud(os, mc.gicp), pg = prepare_gicp_cloud(ps, mc.gicp);
    const BasinAlign basin(os, ps, mc.gicp);
    // The offset search's score at the truth: a search held there (one finest voxel, no yaw).
    CoarseConfig held = mc.coarse;
    held.search_xy_m = held.search_z_m = held.voxel_m / std::ldexp(1.0, held.levels - 1);
    held.yaw_search_deg = 0.0;
    const double truth_score =
        estimate_offset(os, ps, truth, held, SphereRegion{ko.T_map_sensor.translation(), mc.sphere.r}).score;
    std::printf("    cand %zu own %d peer %d, %.1f m apart, pts %zu/%zu, yaw truth %.1f, offset score at the truth %.2f:\n", c,
                ko.keyframe, kp.keyframe, apart, os.size(), ps.size(), yaw_true, truth_score);
    std::vector<double> yaws;
    for (const YawEstimate& y : backend.estimate_yaws(ko.d, kp.d, kStagePeaks)) yaws.push_back(y.yaw_rad);
    yaws.push_back(yaw_true * M_PI / 180.0);  // the truth's, last
    bool yaw_near[2] = {false, false}, coarse_near = false, fine_right = false, t0_right = false, t0_near = false,
         conditioned = false;
    for (size_t k = 0; k < yaws.size(); ++k) {
      const bool truth_yaw = k + 1 == yaws.size();
      const bool merges = !truth_yaw && static_cast<int>(k) < mc.candidates.yaw_hypotheses;
      const double off = std::abs(std::remainder(yaws[k] * 180.0 / M_PI - yaw_true, 360.0));
      if (!truth_yaw && off <= kYawNearDeg) yaw_near[merges ? 0 : 1] = true;
      const Pose T0 = initial_transform(ko.T_map_sensor, kp.T_map_sensor, yaws[k]);
      const CoarseResult cr = estimate_offset(os, ps, T0, mc.coarse, SphereRegion{ko.T_map_sensor.translation(), mc.sphere.r});
      const Pose Tb = basin(cr.T_target_source);
      const GicpResult g = align_gicp(*og, *pg, Tb, mc.gicp);
      auto local = [&](const Pose& T) { return (truth * at - T * at).norm(); };
      const double te = translation_error(truth, g.T_target_source), re = rotation_error_deg(truth, g.T_target_source);
      auto at_place = [&](const Pose& T) { return local(T) <= kSphereRightM && rotation_error_deg(truth, T) <= kSphereRightDeg; };
      const bool right = at_place(g.T_target_source);
      const GicpResult g0 = align_gicp(*og, *pg, basin(T0), mc.gicp);
      const bool right0 = at_place(g0.T_target_source);
      if (merges) {
        t0_right = t0_right || right0, t0_near = t0_near || local(T0) <= kStartNearM;
        coarse_near = coarse_near || local(cr.T_target_source) <= kStartNearM, fine_right = fine_right || right;
        conditioned = conditioned || (right && g.min_eigenvalue >= mc.verify.min_eigenvalue);
      }
      if (truth_yaw) t.fine_right_truth_yaw += right;
      std::printf("      %s %6.1f (off %5.1f): T0 %5.2f m, coarse %5.2f m %4.2f deg (score %.2f), basin %5.2f m, fine %5.2f m "
                  "%4.2f deg (origin %5.2f m) eig %.2f%s; from T0: fine %5.2f m (origin %5.2f m) eig %.2f%s\n",
                  truth_yaw ? "truth" : merges ? "peak*" : "peak ", yaws[k] * 180.0 / M_PI, off, local(T0),
                  local(cr.T_target_source), rotation_error_deg(truth, cr.T_target_source), cr.score, local(Tb),
                  local(g.T_target_source), re, te, g.min_eigenvalue, right ? " AT PLACE" : "", local(g0.T_target_source),
                  translation_error(truth, g0.T_target_source), g0.min_eigenvalue, right0 ? " AT PLACE" : "");
    }
    t.yaw_near[0] += yaw_near[0];
    t.yaw_near[1] += yaw_near[0] || yaw_near[1];
    t.coarse_near += coarse_near;
    t.fine_right += fine_right;
    t.fine_right_conditioned += conditioned;
    t.fine_right_from_t0 += t0_right;
    t.t0_near += t0_near;
  }
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  int cases = 20;
  uint64_t seed = 20261215;
  bool verbose = false, dump = false, oracle = false, stages = false;
  int oracle_yaws = 0;
  int neighbors_per_query = 0;  // 0: CandidateConfig's default
  std::set<std::string> groups = {"balm-same", "balm-own16", "balm-peer16", "balm-far", "gallery", "drift-0.5%"};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--cases" && i + 1 < argc) cases = std::atoi(argv[++i]);
    else if (a == "--seed" && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--verbose") verbose = true;
    else if (a == "--dump") dump = true;
    else if (a == "--oracle") oracle = true;
    else if (a == "--stages") stages = true;
    else if (a == "--only" && i + 1 < argc) {  // sweep cases whose label contains one of these ('|')
      std::stringstream ss(argv[++i]);
      for (std::string l; std::getline(ss, l, '|');) only().push_back(l);
    } else if (a == "--neighbors-per-query" && i + 1 < argc) neighbors_per_query = std::atoi(argv[++i]);
    else if (a == "--oracle-yaws" && i + 1 < argc) oracle = true, oracle_yaws = std::atoi(argv[++i]);
    else if (a == "--groups" && i + 1 < argc) {
      groups.clear();
      std::stringstream ss(argv[++i]);
      for (std::string g; std::getline(ss, g, ',');) groups.insert(g);
    } else {
      std::cerr << "usage: bench_retrieval [--cases N] [--seed S] [--groups g1,...] [--verbose] [--dump] [--oracle | --oracle-yaws N] [--stages] [--neighbors-per-query K] [--only \"S1|S2\"]\n";
      return 2;
    }
  }
  std::printf("retrieval: seed %llu, %d cases a group\n", static_cast<unsigned long long>(seed), cases);
  const auto backend = make_descriptor_backend({});
  CandidateConfig cc;
  if (neighbors_per_query > 0) cc.neighbors_per_query = neighbors_per_query;
  const std::vector<BalmKind> kinds = {BalmKind::Same, BalmKind::Own16, BalmKind::Peer16, BalmKind::Far};
  if (std::any_of(kinds.begin(), kinds.end(), [&](BalmKind k) { return groups.count(balm_name(k)); })) {
    const std::string dir = bench::data_dir() + "/balm";
    if (!std::filesystem::exists(dir + "/poses.txt")) {
      std::printf("balm groups skipped: no data at %s\n", dir.c_str());
    } else {
      const BalmData balm = load_balm(dir, *backend);
      for (size_t i = 0; i < kinds.size(); ++i) {
        if (!groups.count(balm_name(kinds[i]))) continue;
        Tally t;
        t.name = balm_name(kinds[i]);
        std::mt19937_64 rng(seed + i);  // bench_scoreboard's draw: the same splits
        StageTally st;
        for (int c = 0; c < cases; ++c) {
          const BalmSplit s = random_balm_split(balm, kinds[i], rng);
          if (stages) {
            stage_case(st, balm, s, *backend);
            continue;
          }
          score_case(t, balm_side(balm, s.own, s.own16), balm_side(balm, s.peer, s.peer16), cc, verbose, dump, *backend, s.label);
        }
        if (stages)
          std::printf("%-12s right-place candidates %d: a merge yaw peak within %.0f deg %d (of %d peaks %d), offset search "
                      "within %.1f m %d (T0 %d), fine fit at the place %d (min_eigenvalue passed %d; from the true yaw %d, "
                      "from T0 %d)\n",
                      t.name.c_str(), st.pairs, kYawNearDeg, st.yaw_near[0], kStagePeaks, st.yaw_near[1], kStartNearM,
                      st.coarse_near, st.t0_near, st.fine_right, st.fine_right_conditioned, st.fine_right_truth_yaw,
                      st.fine_right_from_t0);
        else t.print();
      }
    }
  }
  auto sim_group = [&](const std::string& name, const sim::SimConfig& base, const std::vector<uint64_t>& seeds) {
    Tally t;
    t.name = name;
    int oracle_right = 0, oracle_wrong = 0;
    for (uint64_t sd : seeds) {
      sim::SimConfig c = base;
      c.seed = sd;
      if (!selected(name + " seed " + std::to_string(sd))) continue;
      const sim::SimOutput s = sim::simulate(c);
      if (oracle) {
        // The nearest cross-robot pair in the truth.
        int bo = 0, bp = 0;
        double best = INFINITY;
        for (size_t i = 0; i < s.robots[0].poses.size(); ++i)
          for (size_t j = 0; j < s.robots[1].poses.size(); ++j)
            if (const double d = (s.robots[0].T_world_sensor(i).translation() - s.robots[1].T_world_sensor(j).translation()).norm();
                d < best)
              best = d, bo = static_cast<int>(i), bp = static_cast<int>(j);
        oracle_merge(s, *backend, bo, bp, oracle_yaws, name + " seed " + std::to_string(sd), oracle_right, oracle_wrong);
        continue;
      }
      score_case(t, sim_side(s, 0, *backend, dump), sim_side(s, 1, *backend, dump), cc, verbose, dump, *backend, "seed " + std::to_string(sd));
    }
    if (oracle) std::printf("%s oracle: %d right, %d wrong of %zu\n", name.c_str(), oracle_right, oracle_wrong, seeds.size());
    else t.print();
  };
  // bench_scoreboard's simulator seeds.
  auto sim_seeds = [&](uint64_t group, int n) {
    std::vector<uint64_t> v;
    for (int k = 0; k < n; ++k) v.push_back(1000 + (seed % 1000) * 100 + group * 10000 + static_cast<uint64_t>(k));
    return v;
  };
  if (groups.count("sweep-mine")) {
    // bench_scoreboard's mine sweep: every ordered robot pair and prefix pair of each run
    // whose nearest cross-robot keyframes are within truly_overlap().
    Tally t;
    t.name = "sweep-mine";
    const std::vector<size_t> prefixes = {20, 40, 60, 80, 120};
    for (uint64_t sd : sim_seeds(4, std::max(1, cases / 10))) {
      const sim::SimOutput s = sim::simulate(sweep_config(sd, sim::WorldType::Mine, 3, 120));
      std::vector<Side> sides;
      for (size_t r = 0; r < s.robots.size(); ++r) sides.push_back(sim_side(s, r, *backend, dump));
      auto prefix = [](Side side, size_t n) {
        n = std::min(n, side.kf.size());
        side.kf.resize(n), side.world.resize(n), side.world_yaw.resize(n);
        return side;
      };
      for (size_t own = 0; own < sides.size(); ++own)
        for (size_t peer = 0; peer < sides.size(); ++peer) {
          if (own == peer) continue;
          for (size_t i : prefixes)
            for (size_t j : prefixes) {
              if (!truly_overlap(nearest_between(s, own, i, peer, j), MergeConfig{}.sphere.r)) continue;
              const std::string label = "seed " + std::to_string(sd) + " robot" + std::to_string(own + 1) + "[0," +
                                        std::to_string(i) + ") <- robot" + std::to_string(peer + 1) + "[0," +
                                        std::to_string(j) + ")";
              if (!selected(label)) continue;
              score_case(t, prefix(sides[own], i), prefix(sides[peer], j), cc, verbose, dump, *backend, label);
            }
        }
    }
    t.print();
  }
  if (groups.count("gallery")) sim_group("gallery", pair_config(0.0, sim::PathMode::Gallery, 120), sim_seeds(3, cases));
  if (groups.count("drift-0.5%")) sim_group("drift-0.5%", pair_config(0.005, sim::PathMode::Overlap, 120), sim_seeds(1, cases));
  return 0;
}
