#include "core/pipeline/merge.hpp"

#include "core/index/place_index.hpp"
#include "core/verify/overlap.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <algorithm>
#include <map>

namespace frame {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Bytes a sphere costs on the wire: int16 x y z relative to the centre (see transport/).
constexpr size_t kBytesPerPoint = 6;

// A yaw peak is refined with GICP only when its offset search scored at least this
// fraction of the best peak's.
constexpr double kGicpCoarseFraction = 0.7;

// The own sphere around one own keyframe, prepared once for all candidates that use it.
struct OwnSphere {
  Cloud points;
  GicpCloudPtr gicp;
  std::unique_ptr<OverlapChecker> overlap;
};

Eigen::Vector3d peer_kf_position(const std::vector<KeyframeDescriptor>& peer, int keyframe) {
  for (const auto& k : peer)
    if (k.keyframe == keyframe) return k.T_map_sensor.translation();
  return Eigen::Vector3d::Zero();
}

// Re-aligns an accepted T12 on larger, coarser spheres (more lever arm for the rotation).
// The result replaces T12 only when it stays within the agreement bounds of it: this
// step refines, it never decides.
void refine(const RobotMap& own, const std::vector<KeyframeDescriptor>& peer, const SphereRequest& peer_sphere,
            const MergeConfig& config, MergeOutcome& out) {
  const SphereConfig& sc = config.sphere;
  if (sc.refine_r <= sc.r) return;
  const auto own_kf = std::find_if(own.keyframes.begin(), own.keyframes.end(),
                                   [&](const KeyframeDescriptor& k) { return k.keyframe == out.match.own_keyframe; });
  if (own_kf == own.keyframes.end()) return;
  const auto peer_points = peer_sphere(out.match.peer_keyframe, sc.refine_r);
  if (!peer_points) return;
  out.submap_bytes += peer_points->size() * kBytesPerPoint;
  const Cloud src = voxel_downsample(*peer_points, sc.refine_voxel_m);
  const Cloud dst = voxel_downsample(own.map.sphere(own_kf->T_map_sensor.translation(), sc.refine_r), sc.refine_voxel_m);
  if (src.size() < 100 || dst.size() < 100) return;
  GicpConfig gc = config.gicp;
  gc.max_correspondence_m = std::max(gc.max_correspondence_m, 2.0 * sc.refine_voxel_m);
  const GicpResult g = align_gicp(dst, src, out.T_own_peer, gc);
  const Eigen::Vector3d at = peer_kf_position(peer, out.match.peer_keyframe);
  if (!agree(g.T_target_source, out.T_own_peer, at, config.verify)) {
    spdlog::debug("refinement moved T12 beyond the agreement bounds: kept the sphere result");
    return;
  }
  out.T_own_peer = g.T_target_source;
}

}  // namespace

const char* to_string(MergeStatus s) { return s == MergeStatus::Merged ? "merged" : "no_overlap"; }

Pose initial_transform(const Pose& T_own_kf, const Pose& T_peer_kf, double yaw_rad) {
  Pose R = Pose::Identity();
  R.linear() = Rz(yaw_rad);
  return leveled_frame(T_own_kf) * R * leveled_frame(T_peer_kf).inverse();
}

MergeOutcome merge_maps(const RobotMap& own, const std::vector<KeyframeDescriptor>& peer,
                        const SphereRequest& peer_sphere, const DescriptorBackend& backend,
                        const MergeConfig& config) {
  const auto t_start = Clock::now();
  MergeOutcome out;
  if (own.keyframes.empty() || peer.empty()) {
    out.reason = own.keyframes.empty() ? "own map has no keyframes" : "peer has no keyframes";
    out.timing.total_ms = ms_since(t_start);
    return out;
  }

  // 1. Place index over the OWN q, queried with every peer q.
  const PlaceIndex index(own.keyframes);
  const std::vector<Candidate> candidates = find_candidates(index, own.keyframes, peer, config.candidates);
  out.timing.query_ms = ms_since(t_start);

  // 2. Refine the best few candidates: T0 -> spheres -> offset -> GICP -> quality.
  const auto t_reg = Clock::now();
  const double r_sphere = config.sphere.r;
  std::map<int, OwnSphere> own_spheres;
  std::vector<Hypothesis> hypotheses;
  std::vector<MergeMatch> matches;
  std::vector<std::pair<size_t, size_t>> sizes;
  const int n_refine = std::min<int>(config.verify.max_refined, static_cast<int>(candidates.size()));
  for (int c = 0; c < n_refine; ++c) {
    const Candidate& cand = candidates[c];
    const KeyframeDescriptor& kf_own = own.keyframes[cand.own];
    const KeyframeDescriptor& kf_peer = peer[cand.peer];

    auto peer_points = peer_sphere(kf_peer.keyframe, r_sphere);
    if (!peer_points || peer_points->size() < 100) {
      spdlog::debug("candidate {}: peer sphere around keyframe {} unavailable", c, kf_peer.keyframe);
      continue;
    }
    out.submap_bytes += peer_points->size() * kBytesPerPoint;
    const Cloud peer_ds = voxel_downsample(*peer_points, config.sphere.voxel_m);

    OwnSphere& os = own_spheres[cand.own];
    if (!os.gicp) {
      os.points = voxel_downsample(own.map.sphere(kf_own.T_map_sensor.translation(), r_sphere), config.sphere.voxel_m);
      os.gicp = prepare_gicp_cloud(os.points, config.gicp);
      os.overlap = std::make_unique<OverlapChecker>(os.points, kf_own.T_map_sensor.translation(), r_sphere,
                                                    config.verify.inlier_m);
    }
    if (os.points.size() < 100) continue;

    // T0 for each yaw peak of w, offset search, GICP. A tunnel seen from its two ends
    // correlates both ways: the alignment that constrains the translation best wins
    // (the wrong one slides along the tunnel axis, its Hessian's smallest eigenvalue low).
    const GicpCloudPtr src = prepare_gicp_cloud(peer_ds, config.gicp);
    Hypothesis h;
    YawEstimate yaw;
    double best = -1.0;
    double coarse_score = 0.0;
    // GICP is most of the cost: a yaw peak whose offset search scored far below the best
    // one's does not get it.
    struct Start { YawEstimate yaw; CoarseResult coarse; };
    std::vector<Start> starts;
    for (const YawEstimate& y : backend.estimate_yaws(kf_own.d, kf_peer.d, config.candidates.yaw_hypotheses)) {
      const Pose T0 = initial_transform(kf_own.T_map_sensor, kf_peer.T_map_sensor, y.yaw_rad);
      starts.push_back({y, estimate_offset(os.points, peer_ds, T0, config.coarse,
                                           SphereRegion{kf_own.T_map_sensor.translation(), r_sphere})});
    }
    double best_coarse = 0.0;
    for (const Start& st : starts) best_coarse = std::max(best_coarse, st.coarse.score);
    for (const Start& st : starts) {
      spdlog::debug("candidate {}: yaw peak {:.1f} deg, offset search {:.2f}", c, st.yaw.yaw_rad * 180 / M_PI,
                    st.coarse.score);
      if (st.coarse.score < kGicpCoarseFraction * best_coarse) continue;
      const GicpResult g = align_gicp(*os.gicp, *src, st.coarse.T_target_source, config.gicp);
      Quality q = quality_of(g);
      const OverlapStats ov = os.overlap->check(peer_ds, g.T_target_source);
      q.inlier_ratio = ov.ratio;
      q.surface_rms_m = ov.surface_rms_m;
      const double score = q.inlier_ratio * q.min_eigenvalue;
      if (score <= best) continue;
      best = score, yaw = st.yaw, coarse_score = st.coarse.score;
      h.T_own_peer = g.T_target_source;
      h.quality = q;
    }
    h.candidate = c;
    h.own_position = kf_own.T_map_sensor.translation();
    h.peer_position = kf_peer.T_map_sensor.translation();
    check_thresholds(h, config.verify);
    spdlog::debug("candidate {} (own {}, peer {}, d={:.3f}, yaw={:.1f}): coarse {:.2f}, rmse {:.3f}, inliers {:.2f}, "
                  "surface {:.3f}, eig {:.3f} -> {}", c, kf_own.keyframe, kf_peer.keyframe, cand.distance,
                  yaw.yaw_rad * 180 / M_PI, coarse_score, h.quality.rmse_m, h.quality.inlier_ratio, h.quality.surface_rms_m,
                  h.quality.min_eigenvalue,
                  h.passes ? "pass" : h.failed);
    hypotheses.push_back(h);
    matches.push_back({kf_own.keyframe, kf_peer.keyframe, cand.distance, yaw.yaw_rad * 180.0 / M_PI});
    sizes.emplace_back(os.points.size(), peer_ds.size());
    // Settled: enough independent candidates agree and none disagrees.
    const Decision early = decide(hypotheses, config.verify);
    if (early.accepted >= 0 && early.rivals == 0 && early.support >= config.verify.settle_support) break;
  }
  out.candidates_tried = static_cast<int>(hypotheses.size());
  out.hypotheses = hypotheses;

  // 3. Verification decides.
  const Decision d = decide(hypotheses, config.verify);
  out.reason = d.reason;
  if (d.accepted >= 0) {
    const Hypothesis& h = hypotheses[d.accepted];
    out.status = MergeStatus::Merged;
    out.T_own_peer = h.T_own_peer;
    out.quality = h.quality;
    out.match = matches[d.accepted];
    out.own_sphere_points = sizes[d.accepted].first;
    out.peer_sphere_points = sizes[d.accepted].second;
    refine(own, peer, peer_sphere, config, out);
  } else if (!hypotheses.empty()) {
    out.match = matches.front();
    out.quality = hypotheses.front().quality;
  }
  out.timing.registration_ms = ms_since(t_reg);
  out.timing.total_ms = ms_since(t_start);
  return out;
}

}  // namespace frame
