#include "core/pipeline/merge.hpp"

#include "core/index/place_index.hpp"
#include "core/registration/basin.hpp"
#include "core/registration/kdtree.hpp"
#include "core/verify/free_space.hpp"
#include "core/verify/overlap.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <chrono>
#include <map>
#include <set>

namespace frame {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Bytes a sphere costs on the wire: int16 x y z relative to the centre (see transport/).
constexpr size_t kBytesPerPoint = 6;

// A sphere with fewer points than this after downsampling is not worth a fit.
constexpr size_t kMinSpherePoints = 100;

// A yaw peak is refined with GICP only when its offset search scored at least this
// fraction of the best peak's.
constexpr double kGicpCoarseFraction = 0.7;

// A sphere of the own map, prepared once for every fit against it.
struct OwnSphere {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Cloud points;
  GicpCloudPtr gicp;
  std::unique_ptr<OverlapChecker> overlap;
  GicpCloudPtr basin;  // points at kBasinVoxelM, prepared for the first candidate that gets GICP
  // The offset search's target, prepared for the first candidate and kept for every yaw peak
  // of every candidate on this keyframe (its grids are built once where a search reaches
  // the whole sphere).
  std::unique_ptr<CoarseTarget> coarse;
};

OwnSphere cut_own_sphere(const RobotMap& own, const Eigen::Vector3d& centre, const MergeConfig& config) {
  OwnSphere s;
  s.centre = centre;
  s.points = own.map.downsampled_sphere(centre, config.sphere.r, config.sphere.voxel_m);
  s.gicp = prepare_gicp_cloud(s.points, config.gicp);
  s.overlap = std::make_unique<OverlapChecker>(s.points, centre, config.sphere.r, config.verify.inlier_m);
  return s;
}

// The peer's side of one fit: its sphere, downsampled and prepared.
struct PeerSphere {
  Cloud points;
  GicpCloudPtr gicp;
  GicpCloudPtr basin;  // points at kBasinVoxelM (candidates only), prepared on first use
};

// The basin side of a sphere, prepared once: candidates that share an own (or a peer)
// keyframe fit against the same sphere.
const GicpCloud& basin_of(const Cloud& points, GicpCloudPtr& basin, const GicpConfig& gc) {
  if (!basin) basin = prepare_basin_cloud(points, gc);
  return *basin;
}

// Whether the refinement's fit at `voxel` takes its source (peer) points thinned to every
// other voxel (thin_checkerboard()): at the finest size of the ladder only. That fit's cost
// is the kNN covariances of its source points and of the target points they pair (the
// finest clouds hold about twice the points of the middle size), and its part in the
// ladder is the finer target: its surfaces, voxel-sized planes and correspondences stay at
// the finest size, while a point in two still holds tens of thousands of points on 25 m.
// Thinning the coarser sizes too saves little more and moves T12 several times as far.
bool thins_refinement_source(double voxel, double finest) { return voxel == finest; }

// One side of a wide sphere (SphereConfig::refine_r): a 25 m cut visits 300-450k map points
// and its kNN covariances are most of a wide fit's preparation, so each side is cut once a
// merge and shared by the fits on it. Cut and downsampled once, to `finest`; the coarser
// sizes come from that cloud (a tenth of the raw points). Each size is prepared for GICP
// on first use. The context fits keep their own (a direct cut at refine_voxel_m, on which
// the context rule's limits were set), the refinement its ladder from the finest size.
struct WideSphere {
  struct Level {
    Cloud points;
    GicpCloudPtr gicp;
  };
  double finest = 0.0;
  std::map<double, Level> levels;           // by voxel size; `finest` holds the cut
  std::unique_ptr<OverlapChecker> overlap;  // own side: the context fit's (at refine_voxel_m)
  std::unique_ptr<CoarseTarget> coarse;     // own side: the wide offset search's target
  std::map<double, Level> thinned;          // peer side: the refinement's thinned sources, by voxel size

  Level& at(double voxel) {
    auto it = levels.find(voxel);
    if (it == levels.end()) it = levels.emplace(voxel, Level{voxel_downsample(levels.at(finest).points, voxel), {}}).first;
    return it->second;
  }
  // at(voxel) with its points thinned by thin_checkerboard(): its own cloud and preparation.
  Level& thinned_at(double voxel) {
    auto it = thinned.find(voxel);
    if (it == thinned.end()) it = thinned.emplace(voxel, Level{thin_checkerboard(at(voxel).points, voxel), {}}).first;
    return it->second;
  }
};

// Both sides of a wide fit at `voxel`, prepared for GICP: side by side when neither is
// (prepare_gicp_pair()), else the one that is not.
void prepare_wide(WideSphere::Level& own, WideSphere::Level& peer, const GicpConfig& gc) {
  if (!own.gicp && !peer.gicp) {
    GicpCloudPair p = prepare_gicp_pair(own.points, peer.points, gc);
    own.gicp = std::move(p.target);
    peer.gicp = std::move(p.source);
    return;
  }
  if (!own.gicp) own.gicp = prepare_gicp_cloud(own.points, gc);
  if (!peer.gicp) peer.gicp = prepare_gicp_cloud(peer.points, gc);
}

// GICP from `start`, then the overlap figures that verification needs.
void fit(const OwnSphere& own, const PeerSphere& peer, const Pose& start, const GicpConfig& gc, Hypothesis& h) {
  const GicpResult g = align_gicp(*own.gicp, *peer.gicp, start, gc);
  h.T_own_peer = g.T_target_source;
  h.quality.fitness = g.fitness;
  h.quality.rmse_m = g.rmse_m;
  h.quality.gicp_inlier_ratio = g.inlier_ratio;
  h.quality.min_eigenvalue = g.min_eigenvalue;
  if (g.inliers > 0) h.quality.information = g.H.bottomRightCorner<3, 3>() / static_cast<double>(g.inliers);
  const OverlapStats ov = own.overlap->check(peer.points, g.T_target_source);
  h.quality.common_points = ov.common;
  h.quality.common_inlier_ratio = ov.ratio;
  h.quality.surface_rms_m = ov.surface_rms_m;
  h.quality.surface_noise_m = ov.surface_noise_m;
  h.quality.peer_noise_m = ov.peer_noise_m;
  h.quality.surface_bend_m = ov.surface_bend_m;
  h.quality.surface_points = ov.surface_points;
  h.quality.surface_bend_points = ov.surface_bend_points;
}

std::vector<Eigen::Vector3d> peer_path_of(const std::vector<KeyframeDescriptor>& peer) {
  std::vector<const KeyframeDescriptor*> order;
  for (const auto& k : peer) order.push_back(&k);
  std::sort(order.begin(), order.end(), [](auto* a, auto* b) { return a->keyframe < b->keyframe; });
  std::vector<Eigen::Vector3d> path;
  for (const auto* k : order) path.push_back(k->T_map_sensor.translation());
  return path;
}

// The merge in progress: what was fetched, fitted and spent.
struct Session {
  Session(const RobotMap& own_map, const std::vector<KeyframeDescriptor>& peer_keyframes, const SphereRequest& sphere_request,
          const DescriptorBackend& descriptor_backend, const MergeConfig& merge_config, const PlaceIndex& own_index,
          const PeerWRequest& peer_w_request, const MergeCancelled& is_cancelled)
      : own(own_map), peer(peer_keyframes), request(sphere_request), backend(descriptor_backend), config(merge_config),
        index(own_index), peer_path(peer_path_of(peer_keyframes)), peer_w(&peer_w_request), cancelled(&is_cancelled) {}

  const RobotMap& own;
  const std::vector<KeyframeDescriptor>& peer;
  const SphereRequest& request;
  const DescriptorBackend& backend;
  const MergeConfig& config;
  const PlaceIndex& index;                 // over the own q
  std::vector<Eigen::Vector3d> peer_path;  // peer keyframe positions, in keyframe order
  std::map<int, OwnSphere> own_spheres;  // by own keyframe index
  // The peer spheres of the candidates, downsampled and prepared, by index into `peer`: a
  // peer keyframe is often matched by several own ones. (A confirmation's peer sphere is
  // the part its lead did not hold, so it is not one of these.)
  std::map<int, PeerSphere> peer_prepared;
  std::vector<Hypothesis> hypotheses;
  size_t submap_bytes = 0;

  // Spheres fetched, by peer keyframe and radius: candidates often share a peer keyframe,
  // and a sphere should cross the network once a merge. Callers get a pointer into the
  // cache (std::map nodes do not move), not a copy of the points.
  std::map<std::pair<int, double>, Cloud> peer_spheres;
  // Own keyframe positions, for the nearest own keyframe of a predicted place (built on
  // first use: a k-d tree instead of a scan over every own keyframe).
  Cloud own_positions;
  std::unique_ptr<KdTree> own_position_tree;
  // Peer keyframe positions in s.peer's order, for the confirmation sites near a peer
  // keyframe (built on first use, like the own one).
  Cloud peer_positions;
  std::unique_ptr<KdTree> peer_position_tree;
  // The peer's descriptors completed with the w asked for (by index into `peer`).
  const PeerWRequest* peer_w;
  std::map<int, Descriptor> peer_descriptors;
  // The wide spheres, own ones by centre (bitwise) and peer ones by keyframe: the
  // refinement's and the context fits'.
  using OwnWide = std::map<std::array<double, 3>, WideSphere>;
  using PeerWide = std::map<int, WideSphere>;
  OwnWide own_wide, own_context;
  PeerWide peer_wide, peer_context;
  const MergeCancelled* cancelled;  // MergeCancelled; not set: never
  // The peer's q, for the look-alike gate in the peer's map (built on first use).
  std::unique_ptr<PlaceIndex> peer_index;

  bool cancel_requested() const { return *cancelled && (*cancelled)(); }

  // peer[i]'s descriptor with its w, or nullptr when the peer gave none of the backend's size.
  const Descriptor* peer_descriptor(int i) {
    const KeyframeDescriptor& k = peer[i];
    if (!k.d.w.empty() || !*peer_w) return &k.d;
    if (auto it = peer_descriptors.find(i); it != peer_descriptors.end()) return &it->second;
    auto w = (*peer_w)(k.keyframe);
    if (!w || w->size() != static_cast<size_t>(backend.w_size())) return nullptr;
    Descriptor d;
    d.q = k.d.q;
    d.w = std::move(*w);
    return &peer_descriptors.emplace(i, std::move(d)).first->second;
  }

  const Cloud* fetch(int peer_keyframe, double r) {
    const auto key = std::make_pair(peer_keyframe, r);
    if (auto it = peer_spheres.find(key); it != peer_spheres.end()) return &it->second;
    auto points = request(peer_keyframe, r);
    if (!points) return nullptr;
    submap_bytes += points->size() * kBytesPerPoint;
    return &peer_spheres.emplace(key, std::move(*points)).first->second;
  }

  // The own wide sphere of `cache` around `centre`, cut at `finest` on first use.
  WideSphere& own_wide_at(OwnWide& cache, const Eigen::Vector3d& centre, double finest) {
    const std::array<double, 3> key{centre.x(), centre.y(), centre.z()};
    auto it = cache.find(key);
    if (it == cache.end()) {
      WideSphere w;
      w.finest = finest;
      w.levels.emplace(finest, WideSphere::Level{own.map.downsampled_sphere(centre, config.sphere.refine_r, finest), {}});
      it = cache.emplace(key, std::move(w)).first;
    }
    return it->second;
  }

  // The peer wide sphere of `cache` around peer keyframe `peer_keyframe` (fetched),
  // downsampled to `finest` on first use; nullptr when the peer did not answer.
  WideSphere* peer_wide_at(PeerWide& cache, int peer_keyframe, double finest) {
    if (auto it = cache.find(peer_keyframe); it != cache.end()) return &it->second;
    const Cloud* points = fetch(peer_keyframe, config.sphere.refine_r);
    if (!points) return nullptr;
    WideSphere w;
    w.finest = finest;
    w.levels.emplace(finest, WideSphere::Level{voxel_downsample(*points, finest), {}});
    return &cache.emplace(peer_keyframe, std::move(w)).first->second;
  }

  // Indices into s.peer of the peer keyframes within r_m of p, ascending. A float bound a
  // little wider than r_m: the caller filters on its exact distance.
  std::vector<uint32_t> peer_keyframes_near(const Eigen::Vector3d& p, double r_m) {
    if (!peer_position_tree) {
      for (const auto& k : peer) peer_positions.push_back(k.T_map_sensor.translation().cast<float>());
      peer_position_tree = std::make_unique<KdTree>(peer_positions);
    }
    return within_radius(*peer_position_tree, p.cast<float>(), static_cast<float>(1.001 * r_m * r_m) + 1e-3f);
  }

  // The own keyframe nearest to p within max_m, or -1.
  int nearest_own_keyframe(const Eigen::Vector3d& p, double max_m) {
    if (!own_position_tree) {
      for (const auto& k : own.keyframes) own_positions.push_back(k.T_map_sensor.translation().cast<float>());
      own_position_tree = std::make_unique<KdTree>(own_positions);
    }
    float d2 = 0.0f;
    return static_cast<int>(nearest_within(*own_position_tree, p.cast<float>(), static_cast<float>(max_m * max_m), &d2));
  }
};

// The peer's path under T12 (core/verify/free_space): a few hundred voxel look-ups a
// fit, measured for every fit so that its verdict has every check.
// h.peer_position must be set: the graze allowance grows with the distance from it.
void measure_path(const Session& s, Hypothesis& h) {
  const VerifyConfig& v = s.config.verify;
  PathBend bend;
  if (v.path_grazes) bend = {h.peer_position, v.bend_m_per_m, v.max_bend_m, v.path_graze_window_m};
  const PathCheck pc = check_peer_path(s.own.map, s.peer_path, h.T_own_peer, v.path_clearance_m, bend,
                                       static_cast<size_t>(std::max(0, v.max_path_collisions)));
  h.quality.path_samples = pc.samples;
  h.quality.path_collisions = pc.collisions;
  h.quality.path_grazes = pc.grazes;
}

Hypothesis finish_candidate(const Session& s, int c, const Candidate& cand, const OwnSphere& os, const PeerSphere& ps,
                            Hypothesis best);
Hypothesis widen_conditioning(Session& s, const Candidate& cand, const OwnSphere& os, const PeerSphere& ps,
                              Hypothesis h);

// One candidate pair: T0 for each yaw peak of w, offset search, GICP; the better fit
// (core/verify's one ranking rule) is kept.
// A tunnel seen from its two ends correlates both ways: the alignment that constrains the
// translation best wins (the wrong one slides along the tunnel axis, its eigenvalue low).
std::optional<Hypothesis> refine_candidate(Session& s, int c, const Candidate& cand) {
  const MergeConfig& config = s.config;
  const KeyframeDescriptor& kf_own = s.own.keyframes[cand.own];
  const KeyframeDescriptor& kf_peer = s.peer[cand.peer];
  const auto peer_points = s.fetch(kf_peer.keyframe, config.sphere.r);
  if (!peer_points || peer_points->size() < kMinSpherePoints) {
    spdlog::debug("candidate {}: peer sphere around keyframe {} unavailable", c, kf_peer.keyframe);
    return std::nullopt;
  }
  auto pit = s.peer_prepared.find(cand.peer);
  if (pit == s.peer_prepared.end()) {
    PeerSphere prepared;
    prepared.points = voxel_downsample(*peer_points, config.sphere.voxel_m);
    prepared.gicp = prepare_gicp_cloud(prepared.points, config.gicp);
    pit = s.peer_prepared.emplace(cand.peer, std::move(prepared)).first;
  }
  PeerSphere& ps = pit->second;
  auto it = s.own_spheres.find(cand.own);
  if (it == s.own_spheres.end())
    it = s.own_spheres.emplace(cand.own, cut_own_sphere(s.own, kf_own.T_map_sensor.translation(), config)).first;
  OwnSphere& os = it->second;
  if (os.points.size() < kMinSpherePoints) return std::nullopt;
  const Descriptor* d_peer = s.peer_descriptor(cand.peer);  // w comes with the sphere
  if (!d_peer) return std::nullopt;

  // GICP is most of the cost: a yaw peak whose offset search scored far below the best
  // one's does not get it.
  struct Start { YawEstimate yaw; CoarseResult coarse; };
  std::vector<Start> starts;
  double best_coarse = 0.0;
  if (!os.coarse)
    os.coarse = std::make_unique<CoarseTarget>(
        prepare_coarse_target(os.points, config.coarse, SphereRegion{os.centre, config.sphere.r}));
  for (const YawEstimate& y : s.backend.estimate_yaws(kf_own.d, *d_peer, config.candidates.yaw_hypotheses)) {
    const Pose T0 = initial_transform(kf_own.T_map_sensor, kf_peer.T_map_sensor, y.yaw_rad);
    starts.push_back({y, estimate_offset(*os.coarse, ps.points, T0)});
    best_coarse = std::max(best_coarse, starts.back().coarse.score);
  }
  std::optional<Hypothesis> best;
  std::optional<BasinAlign> basin;  // built for the first start that gets GICP
  for (const Start& st : starts) {
    spdlog::debug("candidate {}: yaw peak {:.1f} deg, offset search {:.2f}", c, st.yaw.yaw_rad * 180 / M_PI,
                  st.coarse.score);
    if (st.coarse.score < kGicpCoarseFraction * best_coarse) continue;
    if (s.cancel_requested()) return std::nullopt;  // merge_maps() reports it
    if (!basin)
      basin.emplace(basin_of(os.points, os.basin, config.gicp), basin_of(ps.points, ps.basin, config.gicp), config.gicp);
    Hypothesis h;
    fit(os, ps, (*basin)(st.coarse.T_target_source), config.gicp, h);
    h.yaw_deg = st.yaw.yaw_rad * 180.0 / M_PI;
    h.peer_position = kf_peer.T_map_sensor.translation();
    measure_path(s, h);
    judge(h, config.verify);
    if (!best || better(h, *best, config.verify)) best = h;
  }
  if (!best) return std::nullopt;
  return widen_conditioning(s, cand, os, ps, finish_candidate(s, c, cand, os, ps, std::move(*best)));
}

// Names a candidate's fit and logs it.
Hypothesis finish_candidate(const Session& s, int c, const Candidate& cand, const OwnSphere& os, const PeerSphere& ps,
                            Hypothesis best) {
  const KeyframeDescriptor& kf_own = s.own.keyframes[cand.own];
  const KeyframeDescriptor& kf_peer = s.peer[cand.peer];
  best.candidate = c;
  best.own_keyframe = kf_own.keyframe;
  best.peer_keyframe = kf_peer.keyframe;
  best.descriptor_distance = cand.distance;
  best.own_position = os.centre;
  best.own_points = os.points.size();
  best.peer_points = ps.points.size();
  spdlog::debug("candidate {} (own {}, peer {}, d={:.3f}, yaw={:.1f}): rmse {:.3f}, inliers {:.2f}, surface {:.3f}, "
                "eig {:.3f}, path {} -> {} failure(s)", c, best.own_keyframe, best.peer_keyframe, cand.distance,
                best.yaw_deg, best.quality.rmse_m, best.quality.common_inlier_ratio, best.quality.surface_rms_m,
                best.quality.min_eigenvalue, best.quality.path_collisions, best.verdict.failures());
  return best;
}

// A predicted peer sphere is tried where the own map holds data in it: an own keyframe's
// sphere shares at least half its volume (two spheres of radius r whose centres are d apart
// share (4r + d)(2r - d)^2 / 16r^3 of it, one half at d = 0.695 r). Two robots that drove
// the same tunnel 5-7 m apart (a wide gallery, the other lane) still map most of each
// other's spheres, and every predicted site of theirs lies that far from the own keyframes
// (unit: sphere radii).
constexpr double kSiteOwnKeyframeR = 0.695;

// Peer keyframes where hypothesis `h` predicts overlap with new data: at least
// independent_m from its peer keyframe, mapped by its T12 within kSiteOwnKeyframeR r of
// an own keyframe (so the own map holds data there). Best first: close to the own
// trajectory, and about r from the first sphere, where most of the sphere is new. A radius
// query, not a scan over every peer keyframe: the candidates lie within 2r.
std::vector<std::pair<int, int>> confirmation_sites(Session& s, const Hypothesis& h) {
  const double r = s.config.sphere.r;
  struct Site { double score; int peer; int own; };
  std::vector<Site> sites;
  for (const uint32_t j : s.peer_keyframes_near(h.peer_position, 2.0 * r)) {
    const Eigen::Vector3d p = s.peer[j].T_map_sensor.translation();
    const double d = (p - h.peer_position).norm();
    if (d < s.config.verify.independent_m || d > 2.0 * r) continue;
    const Eigen::Vector3d predicted = h.T_own_peer * p;
    const int own = s.nearest_own_keyframe(predicted, kSiteOwnKeyframeR * r);
    if (own < 0) continue;
    const double nearest = (s.own.keyframes[own].T_map_sensor.translation() - predicted).norm();
    sites.push_back({nearest + std::abs(std::min(d, r) - r), static_cast<int>(j), own});
  }
  std::sort(sites.begin(), sites.end(), [](const Site& a, const Site& b) { return a.score < b.score; });
  std::vector<std::pair<int, int>> out;
  for (const Site& site : sites) {
    if (static_cast<int>(out.size()) >= s.config.verify.confirmations) break;
    // Two confirmations on the same stretch are one opinion.
    const bool apart = std::all_of(out.begin(), out.end(), [&](const std::pair<int, int>& o) {
      return (s.peer[o.first].T_map_sensor.translation() - s.peer[site.peer].T_map_sensor.translation()).norm() >=
             s.config.verify.independent_m;
    });
    if (apart) out.emplace_back(site.peer, site.own);
  }
  return out;
}

// Distance from keyframe i's q to the nearest q of a keyframe of the same map more than r
// away: small where that map holds a look-alike of the place (one robot, one sensor, so q
// compares well). Infinity when there is none.
double look_alike_distance(const PlaceIndex& index, const std::vector<KeyframeDescriptor>& keyframes, int i,
                           double r) {
  const Eigen::Vector3d at = keyframes[i].T_map_sensor.translation();
  // Nearest q first, k doubling: the answer is usually among the first few, and asking for
  // every keyframe at once made this linear in the map.
  const int n = static_cast<int>(index.size());
  for (int k = std::min(16, n), done = 0; done < n; done = k, k = std::min(2 * k, n)) {
    const std::vector<Neighbor> nn = index.knn(keyframes[i].d.q, k);
    for (size_t j = static_cast<size_t>(done); j < nn.size(); ++j)
      if ((keyframes[nn[j].index].T_map_sensor.translation() - at).norm() > r) return nn[j].distance;
    if (k == n) break;
  }
  return std::numeric_limits<double>::infinity();
}

// The look-alike gate at a candidate's own place.
RuleResult own_look_alike(const Session& s, const Candidate& cand) {
  return look_alike_gate(look_alike_distance(s.index, s.own.keyframes, cand.own, s.config.sphere.r), s.config.verify);
}

// The look-alike gate at cand's peer place, in the peer's map (every peer keyframe's q is
// received).
RuleResult peer_look_alike(Session& s, const Candidate& cand) {
  if (!s.peer_index) s.peer_index = std::make_unique<PlaceIndex>(s.peer);
  return look_alike_gate(look_alike_distance(*s.peer_index, s.peer, cand.peer, s.config.sphere.r), s.config.verify,
                         Rule::peer_look_alike);
}

// The look-alike gates of h's places, where not applied yet: the own one, and the peer's
// (in the peer's map, whose every keyframe q was received) when verify.peer_look_alike or
// verify.peer_look_alike_independence reads it.
void apply_look_alike_gates(Session& s, const Candidate& cand, Hypothesis& h) {
  if (!h.look_alike.applied) h.look_alike = own_look_alike(s, cand);
  const VerifyConfig& v = s.config.verify;
  if (!(v.peer_look_alike || v.peer_look_alike_independence || v.peer_look_alike_silent_own) ||
      h.peer_look_alike.applied)
    return;
  h.peer_look_alike = peer_look_alike(s, cand);
}

// A confirmation's common volume counted from the own side too (Quality::reverse_*,
// VerifyConfig::confirm_sparse_side): the own points of its sphere outside the lead's
// sphere (whose peer points the confirmation does not hold), against its fresh peer points.
// Measured only where judge_confirmation() reads it (confirmation_reads_own_side()): a
// k-d tree and a nearest-neighbour query an own point, for every confirmation otherwise.
void measure_own_side(const Session& s, const Hypothesis& lead, const OwnSphere& os, const PeerSphere& ps,
                      Hypothesis& c) {
  const double r = s.config.sphere.r;
  const Eigen::Vector3f lead_centre = (c.T_own_peer * lead.peer_position).cast<float>();
  const float r2 = static_cast<float>(r * r);
  Cloud own;
  own.reserve(os.points.size());
  for (const Eigen::Vector3f& p : os.points)
    if ((p - lead_centre).squaredNorm() > r2) own.push_back(p);
  const ReverseOverlap rev = reverse_overlap(own, ps.points, c.T_own_peer, c.peer_position, r,
                                             s.config.verify.inlier_m, s.config.gicp.max_correspondence_m);
  c.quality.reverse_common_points = rev.common;
  c.quality.reverse_inlier_ratio = rev.ratio;
  c.quality.reverse_rmse_m = rev.rmse_m;
  if (!confirmation_reads_own_surface(c.quality, s.config.verify)) return;
  // The surface check from the same side: the own points against the peer's planes.
  const OverlapStats back = OverlapChecker(ps.points, c.peer_position, r, s.config.verify.inlier_m)
                                .check(own, c.T_own_peer.inverse());
  c.quality.reverse_surface_rms_m = back.surface_rms_m;
  c.quality.reverse_surface_points = back.surface_points;
}

// Fits the peer sphere of a confirmation site from h's T12, on the peer points that h's
// own sphere did not hold: the check is then on new data only, and a look-alike place
// that fitted once has to fit again where it predicts the map to continue.
std::optional<Hypothesis> confirm_at(Session& s, const Hypothesis& h, int peer_index, int own_index) {
  const MergeConfig& config = s.config;
  const KeyframeDescriptor& kf_peer = s.peer[peer_index];
  const auto peer_points = s.fetch(kf_peer.keyframe, config.sphere.r);
  if (!peer_points) return std::nullopt;
  Cloud fresh;
  const double r2 = config.sphere.r * config.sphere.r;
  for (const Eigen::Vector3f& p : *peer_points)
    if ((p.cast<double>() - h.peer_position).squaredNorm() > r2) fresh.push_back(p);
  PeerSphere ps;
  ps.points = voxel_downsample(fresh, config.sphere.voxel_m);
  if (ps.points.size() < kMinSpherePoints) return std::nullopt;
  ps.gicp = prepare_gicp_cloud(ps.points, config.gicp);
  const Eigen::Vector3d centre = h.T_own_peer * kf_peer.T_map_sensor.translation();
  const OwnSphere os = cut_own_sphere(s.own, centre, config);
  if (os.points.size() < kMinSpherePoints) return std::nullopt;

  Hypothesis c;
  fit(os, ps, h.T_own_peer, config.gicp, c);
  c.confirmation = true;
  c.candidate = h.candidate;
  c.own_keyframe = s.own.keyframes[own_index].keyframe;
  c.peer_keyframe = kf_peer.keyframe;
  c.yaw_deg = h.yaw_deg;
  c.own_position = centre;
  c.peer_position = kf_peer.T_map_sensor.translation();
  c.own_points = os.points.size();
  c.peer_points = ps.points.size();
  if (confirmation_reads_own_side(c.quality, config.verify)) measure_own_side(s, h, os, ps, c);
  measure_path(s, c);
  judge_confirmation(c, h, config.verify);
  spdlog::debug("confirmation of candidate {} at peer keyframe {}: inliers {:.2f}, surface {:.3f}, eig {:.3f} -> {} "
                "failure(s)", h.candidate, c.peer_keyframe, c.quality.common_inlier_ratio, c.quality.surface_rms_m,
                c.quality.min_eigenvalue, c.verdict.failures());
  return c;
}

// The lead's common volume counted from the own side too (Quality::reverse_*), for the
// strong-lead rule; measured here, for a lead about to be confirmed, not for every fit.
void measure_own_side(const Session& s, const Candidate& cand, Hypothesis& lead) {
  const auto own = s.own_spheres.find(cand.own);
  const auto peer = s.peer_prepared.find(cand.peer);
  if (own == s.own_spheres.end() || peer == s.peer_prepared.end()) return;
  const ReverseOverlap rev = reverse_overlap(own->second.points, peer->second.points, lead.T_own_peer,
                                             lead.peer_position, s.config.sphere.r, s.config.verify.inlier_m,
                                             s.config.gicp.max_correspondence_m);
  lead.quality.reverse_common_points = rev.common;
  lead.quality.reverse_inlier_ratio = rev.ratio;
  lead.quality.reverse_rmse_m = rev.rmse_m;
}

// The lead of `d`, unbacked and unopposed, tested where its T12 predicts overlap. A
// prediction continues a look-alike as well as the place: where the own map repeats the
// matched place (the look-alike gate), only independent candidates confirm.
Decision confirm_lead(Session& s, const std::vector<Candidate>& candidates, Decision d) {
  Hypothesis& lead = s.hypotheses[d.best];
  apply_look_alike_gates(s, candidates[lead.candidate], lead);
  if (place_repeats(lead, s.config.verify)) {
    spdlog::debug("candidate {}: its place has a look-alike (q distance {:.3f} own, {:.3f} peer): no predicted "
                  "confirmation", lead.candidate, lead.look_alike.value,
                  lead.peer_look_alike.applied ? lead.peer_look_alike.value : -1.0);
    return decide(s.hypotheses, s.config.verify);
  }
  measure_own_side(s, candidates[lead.candidate], lead);
  const Hypothesis lead_copy = lead;  // s.hypotheses grows below
  for (const auto& [peer_index, own_index] : confirmation_sites(s, lead_copy)) {
    if (s.cancel_requested()) break;  // merge_maps() reports it
    if (auto cf = confirm_at(s, lead_copy, peer_index, own_index)) s.hypotheses.push_back(std::move(*cf));
    d = decide(s.hypotheses, s.config.verify);
    if (settled(d, s.config.verify)) break;
  }
  return decide(s.hypotheses, s.config.verify);
}

// Own points lie about a voxel apart on a surface of the wide spheres: an inlier distance
// below the voxel would count the spacing, not the fit (unit: context voxels).
constexpr double kContextInlierVoxels = 1.0;

// The context fit of hypothesis h (core/verify/context.hpp): its lead's T12 fitted again on
// the refinement's wider spheres (SphereConfig::refine_r) around its own and peer
// keyframes, at refine_voxel_m, and measured as verification measures a fit. Each side is
// cut directly at refine_voxel_m, once a merge (Session::own_context, peer_context): the
// refinement's 0.5 m cloud comes from its finer cut and holds a fifth fewer points, with a
// wide min_eigenvalue 10-30 % lower than the one the context rule's limits were set on, so
// the two fits are not the same fit. The raw peer sphere is fetched once for both.
// Not fitted (says nothing) without a wider sphere or when a side holds too few points.
ContextFit context_fit(Session& s, const Hypothesis& h) {
  ContextFit out;
  const SphereConfig& sc = s.config.sphere;
  const double voxel = sc.refine_voxel_m;
  if (sc.refine_r <= sc.r || voxel <= 0.0) return out;
  WideSphere* peer_wide = s.peer_wide_at(s.peer_context, h.peer_keyframe, voxel);
  if (!peer_wide) return out;
  WideSphere& own_wide = s.own_wide_at(s.own_context, h.own_position, voxel);
  WideSphere::Level& peer_level = peer_wide->at(voxel);
  WideSphere::Level& own_level = own_wide.at(voxel);
  const Cloud& peer = peer_level.points;
  const Cloud& own = own_level.points;
  if (peer.size() < kMinSpherePoints || own.size() < kMinSpherePoints) return out;
  GicpConfig gc = s.config.gicp;
  gc.max_correspondence_m = std::max(gc.max_correspondence_m, 2.0 * voxel);  // as the refinement's
  prepare_wide(own_level, peer_level, gc);
  const GicpResult g = align_gicp(*own_level.gicp, *peer_level.gicp, h.T_own_peer, gc);
  if (!own_wide.overlap)
    own_wide.overlap = std::make_unique<OverlapChecker>(own, h.own_position, sc.refine_r,
                                                        std::max(s.config.verify.inlier_m, kContextInlierVoxels * voxel));
  const OverlapStats ov = own_wide.overlap->check(peer, g.T_target_source);
  const VerifyConfig& v = s.config.verify;
  const PathCheck pc = check_peer_path(s.own.map, s.peer_path, g.T_target_source, v.path_clearance_m, PathBend{},
                                       static_cast<size_t>(std::max(0, v.max_path_collisions)));
  out.fitted = true;
  out.r_m = sc.refine_r;
  out.voxel_m = voxel;
  out.T_own_peer = g.T_target_source;
  out.moved_m = (g.T_target_source * h.peer_position - h.T_own_peer * h.peer_position).norm();
  out.moved_deg = rotation_error_deg(g.T_target_source, h.T_own_peer);
  out.rmse_m = g.rmse_m;
  out.common_inlier_ratio = ov.ratio;
  out.surface_rms_m = ov.surface_rms_m;
  out.min_eigenvalue = g.min_eigenvalue;
  out.path_collisions = pc.collisions;
  out.own_points = own.size();
  out.peer_points = peer.size();
  spdlog::debug("context of candidate {} (own {}, peer {}): moved {:.2f} m / {:.2f} deg, rmse {:.3f}, inliers {:.2f}, "
                "surface {:.3f}, eig {:.2f}, path {}", h.candidate, h.own_keyframe, h.peer_keyframe, out.moved_m,
                out.moved_deg, out.rmse_m, out.common_inlier_ratio, out.surface_rms_m, out.min_eigenvalue,
                out.path_collisions);
  return out;
}

// The wide offset search (VerifyConfig::wide_search): the offset search of the candidates,
// run on the context spheres from a slid fit. Its coarsest level is the context voxel
// doubled (the context spheres are cut at refine_voxel_m, so a finer level would find holes
// between their points); the translation window is the candidates' (slides of balm's
// tunnel at 16 beams: 5-7 m); the yaw is searched around the slid fit's, which GICP turned
// by up to a few degrees to fit the wrong stretch.
constexpr double kWideSearchYawDeg = 8.0;

std::optional<Pose> wide_offset_start(Session& s, const Hypothesis& h) {
  const SphereConfig& sc = s.config.sphere;
  const double voxel = sc.refine_voxel_m;
  if (sc.refine_r <= sc.r || voxel <= 0.0) return std::nullopt;
  WideSphere* peer_wide = s.peer_wide_at(s.peer_context, h.peer_keyframe, voxel);
  if (!peer_wide) return std::nullopt;
  WideSphere& own_wide = s.own_wide_at(s.own_context, h.own_position, voxel);
  const Cloud& peer = peer_wide->at(voxel).points;
  const Cloud& own = own_wide.at(voxel).points;
  if (peer.size() < kMinSpherePoints || own.size() < kMinSpherePoints) return std::nullopt;
  if (!own_wide.coarse) {
    CoarseConfig cc = s.config.coarse;
    cc.voxel_m = 2.0 * voxel;
    cc.levels = 2;
    cc.yaw_search_deg = kWideSearchYawDeg;
    own_wide.coarse = std::make_unique<CoarseTarget>(
        prepare_coarse_target(own, cc, SphereRegion{h.own_position, sc.refine_r}));
  }
  return estimate_offset(*own_wide.coarse, peer, h.T_own_peer).T_target_source;
}

// h carried to its context fit `ctx` (at least kContextMinEigenvalue): its 10 m figures at
// the wide T12 (GICP statistics without a step: a 10 m fit from there would slide back
// along the axis), judged with the context fit from that T12.
Hypothesis at_wide_fit(Session& s, const OwnSphere& os, const PeerSphere& ps, const Hypothesis& h,
                       const ContextFit& ctx) {
  Hypothesis w = h;
  GicpConfig at_wide = s.config.gicp;
  at_wide.max_iterations = 0;  // the statistics at the wide T12, no step
  fit(os, ps, ctx.T_own_peer, at_wide, w);
  measure_path(s, w);
  w.context = context_fit(s, w);
  w.context.asked = true;
  judge(w, s.config.verify);
  spdlog::debug("candidate {}: on the wide spheres moved {:.2f} m / {:.2f} deg (eig {:.2f}), held {:.2f} m (eig "
                "{:.2f}): {} failure(s)", h.candidate, ctx.moved_m, ctx.moved_deg, ctx.min_eigenvalue,
                w.context.moved_m, w.context.min_eigenvalue, w.verdict.failures());
  return w;
}

// A candidate's fit that fails its conditioning alone (VerifyConfig::wide_conditioning): a
// 10 m sphere in a straight stretch of tunnel leaves the axis free, and GICP stops wherever
// the offset search put it along that axis (and turns it by a degree or two to fit there),
// while the context fit's 25 m spheres hold the bends and side passages that fix it. Where
// the own place has no look-alike (a lattice's surroundings repeat too), the fit is carried
// to those spheres; where they condition it, the wide fit's T12 becomes the hypothesis':
// the 10 m figures are measured at it (GICP statistics without a step: a 10 m fit from there
// would slide back along the axis), and its own context fit, from that T12, decides the
// min_eigenvalue waiver as the context check decides (judge(), context_status(): held and
// conditioned). Where that does not pass, or the fit also put the peer's path through the
// walls (slid 5-7 m, past a bend), the wide offset search (VerifyConfig::wide_search) puts
// it on the place first and the wide fit starts from there: a slid fit's wide fit stays in
// the slid stretch, conditioned there no better than on 10 m. The search chooses a place
// among the surroundings, so it also needs the peer's place to have no look-alike in the
// peer's map: a 20-keyframe own map of a lattice holds one junction and shows no look-alike,
// while the peer's longer map shows that its junction repeats, and the search would put it
// on whichever copy the own map holds. Otherwise the candidate's fit stays as it was, its
// context fit recorded.
Hypothesis widen_conditioning(Session& s, const Candidate& cand, const OwnSphere& os, const PeerSphere& ps,
                              Hypothesis h) {
  const VerifyConfig& v = s.config.verify;
  if (!v.wide_conditioning || !v.context) return h;
  const bool slide = fails_only_conditioning(h);
  const bool search = v.wide_search && slid_into_walls(h);
  if (!slide && !search) return h;
  if (!h.look_alike.applied) h.look_alike = own_look_alike(s, cand);
  if (!h.look_alike.passed) return h;
  if (slide) {
    h.context = context_fit(s, h);
    h.context.asked = true;
    if (h.context.fitted && h.context.min_eigenvalue >= kContextMinEigenvalue) {
      Hypothesis w = at_wide_fit(s, os, ps, h, h.context);
      if (w.passes()) return w;
    }
  }
  if (!search) return h;
  if (!h.peer_look_alike.applied) h.peer_look_alike = peer_look_alike(s, cand);
  if (!h.peer_look_alike.passed) return h;
  const std::optional<Pose> start = wide_offset_start(s, h);
  if (!start) return h;
  Hypothesis from = h;
  from.T_own_peer = *start;
  const ContextFit ctx = context_fit(s, from);
  const double moved_m = (*start * h.peer_position - h.T_own_peer * h.peer_position).norm();
  spdlog::debug("candidate {}: the wide offset search moved it {:.2f} m; its wide fit eig {:.2f}", h.candidate,
                moved_m, ctx.min_eigenvalue);
  if (!ctx.fitted || ctx.min_eigenvalue < kContextMinEigenvalue) return h;
  Hypothesis w = at_wide_fit(s, os, ps, h, ctx);
  w.wide_search_moved_m = moved_m;
  return w.passes() ? w : h;
}

// The decision's contested fits (Decision::contested: the strongest group's lead first),
// each fitted once on its wider surroundings; then decided again. The strongest lead's
// look-alike gate and its fit come first: when the own map repeats its place, or its own
// surroundings do not hold it, the rivals' fits could refute nothing and are not made.
Decision contest(Session& s, const std::vector<Candidate>& candidates, Decision d) {
  while (!d.contested.empty() && !s.cancel_requested()) {
    Hypothesis& lead = s.hypotheses[d.contested.front()];
    const VerifyConfig& v = s.config.verify;
    const bool peer_gate = v.peer_look_alike || v.peer_look_alike_silent_own;
    if (!lead.look_alike.applied || (peer_gate && !lead.peer_look_alike.applied)) {
      apply_look_alike_gates(s, candidates[lead.candidate], lead);
      d = decide(s.hypotheses, s.config.verify);
      continue;
    }
    const auto next = std::find_if(d.contested.begin(), d.contested.end(),
                                   [&](int i) { return !s.hypotheses[i].context.asked; });
    if (next == d.contested.end()) break;
    Hypothesis& h = s.hypotheses[*next];
    h.context = context_fit(s, h);
    h.context.asked = true;
    d = decide(s.hypotheses, s.config.verify);
  }
  return d;
}

// Mean of poses that agree (rotations within degrees): normalised quaternion mean and
// translation mean; exact to first order for rotations this close.
Pose mean_pose(const std::vector<Pose>& poses) {
  const Eigen::Quaterniond q0(poses.front().linear());
  Eigen::Vector4d q = Eigen::Vector4d::Zero();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (const Pose& p : poses) {
    Eigen::Quaterniond qi(p.linear());
    if (qi.dot(q0) < 0) qi.coeffs() *= -1.0;
    q += qi.coeffs();
    t += p.translation();
  }
  Pose out = Pose::Identity();
  out.linear() = Eigen::Quaterniond(q.normalized()).toRotationMatrix();
  out.translation() = t / static_cast<double>(poses.size());
  return out;
}

// Re-aligns an accepted T12 on larger, coarser spheres (more lever arm for the rotation),
// once per voxel size of the ladder (SphereConfig::refine_voxels); the fits within the
// agreement bounds of the sphere result are averaged. This step refines, it never decides:
// with no fit within the bounds T12 stays the sphere result.
// Cost (balm, bench_merge): the raw 25 m spheres hold 300-450k points of the 0.1 m map;
// they are cut and prepared once a merge (WideSphere). The middle size is fitted from the
// sphere result and the others from its result: they start where the middle one converged and stop
// after a few iterations, instead of each walking the whole way from the sphere result. The
// finest fit's source is thinned to every other voxel (thins_refinement_source()).
// prepare_ms: adds the time spent on the clouds (MergeTiming::refinement_prepare_ms).
Refinement refine_accepted(Session& s, const Hypothesis& h, double& prepare_ms) {
  const auto t_start = Clock::now();
  Refinement out;
  out.T_own_peer = h.T_own_peer;
  const SphereConfig& sc = s.config.sphere;
  if (sc.refine_r <= sc.r) return out;
  const std::vector<double> ladder = refine_voxels(sc);
  if (ladder.empty()) return out;
  const auto own_kf = std::find_if(s.own.keyframes.begin(), s.own.keyframes.end(),
                                   [&](const KeyframeDescriptor& k) { return k.keyframe == h.own_keyframe; });
  const auto peer_kf = std::find_if(s.peer.begin(), s.peer.end(),
                                    [&](const KeyframeDescriptor& k) { return k.keyframe == h.peer_keyframe; });
  if (own_kf == s.own.keyframes.end() || peer_kf == s.peer.end()) return out;
  const double finest = *std::min_element(ladder.begin(), ladder.end());
  WideSphere* peer_wide = s.peer_wide_at(s.peer_wide, h.peer_keyframe, finest);
  if (!peer_wide) return out;
  WideSphere& own_wide = s.own_wide_at(s.own_wide, own_kf->T_map_sensor.translation(), finest);
  const Eigen::Vector3d at = peer_kf->T_map_sensor.translation();
  prepare_ms += ms_since(t_start);

  auto fit_at = [&](double voxel, const Pose& start) -> std::optional<Pose> {
    const auto t_prepare = Clock::now();
    WideSphere::Level& src = thins_refinement_source(voxel, finest) ? peer_wide->thinned_at(voxel) : peer_wide->at(voxel);
    WideSphere::Level& dst = own_wide.at(voxel);
    if (src.points.size() < kMinSpherePoints || dst.points.size() < kMinSpherePoints) {
      prepare_ms += ms_since(t_prepare);
      return std::nullopt;
    }
    GicpConfig gc = s.config.gicp;
    gc.max_correspondence_m = std::max(gc.max_correspondence_m, 2.0 * voxel);
    prepare_wide(dst, src, gc);
    prepare_ms += ms_since(t_prepare);
    const Pose T = align_gicp(*dst.gicp, *src.gicp, start, gc).T_target_source;
    ++out.fits;
    if (voxel == finest) {
      out.finest_peer_points = peer_wide->at(voxel).points.size();
      out.finest_source_points = src.points.size();
    }
    if (agree(T, h.T_own_peer, at, s.config.verify)) return T;
    spdlog::debug("refinement at {:.2f} m moved T12 beyond the agreement bounds: not used", voxel);
    return std::nullopt;
  };
  std::vector<Pose> fits;
  const size_t middle = ladder.size() / 2;
  const std::optional<Pose> T_middle = fit_at(ladder[middle], h.T_own_peer);
  if (T_middle) fits.push_back(*T_middle);
  for (size_t i = 0; i < ladder.size(); ++i)
    if (i != middle)
      if (auto T = fit_at(ladder[i], T_middle.value_or(h.T_own_peer))) fits.push_back(*T);
  out.used = static_cast<int>(fits.size());
  if (fits.empty()) return out;
  out.T_own_peer = mean_pose(fits);
  for (const Pose& T : fits) {
    out.spread_m = std::max(out.spread_m, (T * at - out.T_own_peer * at).norm());
    out.spread_deg = std::max(out.spread_deg, rotation_error_deg(T, out.T_own_peer));
  }
  return out;
}

MergeMatch match_of(const Hypothesis& h) {
  return {h.own_keyframe, h.peer_keyframe, h.descriptor_distance, h.yaw_deg};
}

// The outcome as reported: the accepted fit's figures, or those of the closest one.
MergeOutcome report(MergeOutcome out, std::vector<Hypothesis> hypotheses, const Decision& d, Clock::time_point t_start) {
  const int shown = d.merged() ? d.accepted : d.best >= 0 ? d.best : d.closest;
  if (shown >= 0) {
    const Hypothesis& h = hypotheses[shown];
    out.quality = h.quality;
    out.match = match_of(h);
    out.own_sphere_points = h.own_points;
    out.peer_sphere_points = h.peer_points;
  }
  out.status = d.merged() ? MergeStatus::Merged : MergeStatus::NoOverlap;
  out.decision = d;
  out.candidates_tried = static_cast<int>(std::count_if(hypotheses.begin(), hypotheses.end(),
                                                        [](const Hypothesis& h) { return !h.confirmation; }));
  out.hypotheses = std::move(hypotheses);
  out.timing.total_ms = ms_since(t_start);
  return out;
}

}  // namespace

std::vector<double> refine_voxels(const SphereConfig& sc) {
  if (sc.refine_voxel_m <= 0.0) return {};
  return {sc.refine_voxel_m / std::sqrt(2.0), sc.refine_voxel_m, sc.refine_voxel_m * std::sqrt(2.0)};
}

const char* to_string(MergeStatus s) {
  switch (s) {
    case MergeStatus::Merged: return "merged";
    case MergeStatus::NoOverlap: return "no_overlap";
    case MergeStatus::Cancelled: return "cancelled";
  }
  return "?";
}

Pose initial_transform(const Pose& T_own_kf, const Pose& T_peer_kf, double yaw_rad) {
  Pose R = Pose::Identity();
  R.linear() = Rz(yaw_rad);
  return leveled_frame(T_own_kf) * R * leveled_frame(T_peer_kf).inverse();
}

MergeOutcome merge_maps(const RobotMap& own, const std::vector<KeyframeDescriptor>& peer,
                        const SphereRequest& peer_sphere, const DescriptorBackend& backend,
                        const MergeConfig& config, const PeerWRequest& peer_w, const MergeCancelled& cancelled) {
  const auto t_start = Clock::now();
  MergeOutcome out;
  if (own.keyframes.empty() || peer.empty()) {
    Decision none;
    none.outcome = Outcome::no_keyframes;
    return report(std::move(out), {}, none, t_start);
  }

  const PlaceIndex index(own.keyframes);                                          // own q
  const auto candidates = find_candidates(index, own.keyframes, peer, config.candidates);
  out.timing.query_ms = ms_since(t_start);

  const auto t_reg = Clock::now();
  Session s(own, peer, peer_sphere, backend, config, index, peer_w, cancelled);
  // The fits so far, reported as Cancelled (what was judged is kept for the log).
  const auto cancelled_outcome = [&](const Decision& d) {
    out.submap_bytes = s.submap_bytes;
    out.timing.registration_ms = ms_since(t_reg);
    MergeOutcome r = report(std::move(out), std::move(s.hypotheses), d, t_start);
    r.status = MergeStatus::Cancelled;
    r.T_own_peer = Pose::Identity();
    return r;
  };
  Decision d = decide(s.hypotheses, config.verify);
  std::set<int> confirmed;  // candidates whose predicted spheres were tried
  const int n_refine = std::min<int>(config.verify.max_refined, static_cast<int>(candidates.size()));
  for (int c = 0; c < n_refine && !settled(d, config.verify); ++c) {
    if (s.cancel_requested()) return cancelled_outcome(d);
    const auto t_candidate = Clock::now();
    std::optional<Hypothesis> h = refine_candidate(s, c, candidates[c]);
    out.timing.candidates_ms += ms_since(t_candidate);
    if (h) {                                                                                      // fit, judge
      if (config.verify.look_alike_independence || config.verify.peer_look_alike_independence)
        apply_look_alike_gates(s, candidates[c], *h);  // its gates decide how its support is counted
      s.hypotheses.push_back(std::move(*h));
    }
    d = decide(s.hypotheses, config.verify);                                                      // decide
    if (!d.contested.empty()) {                                          // rivals: fit their wider surroundings
      const auto t_context = Clock::now();
      d = contest(s, candidates, d);
      out.timing.context_ms += ms_since(t_context);
    }
    if (wants_confirmation(d, config.verify) && confirmed.insert(s.hypotheses[d.best].candidate).second) {
      const auto t_confirm = Clock::now();
      d = confirm_lead(s, candidates, d);                                  // fit, judge, decide where it predicts
      out.timing.confirmations_ms += ms_since(t_confirm);
    }
  }
  if (s.cancel_requested()) return cancelled_outcome(d);
  const auto t_refine = Clock::now();
  if (d.merged())  // larger spheres, never decides
    out.refinement = refine_accepted(s, s.hypotheses[d.accepted], out.timing.refinement_prepare_ms);
  out.timing.refinement_ms = ms_since(t_refine);
  out.T_own_peer = out.refinement.T_own_peer;
  out.submap_bytes = s.submap_bytes;
  out.timing.registration_ms = ms_since(t_reg);
  return report(std::move(out), std::move(s.hypotheses), d, t_start);
}

}  // namespace frame
