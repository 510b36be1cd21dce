// The egocentric merge of the paper, made robust:
// own k-d tree of q queried with the peer's q -> K candidate pairs -> T0 from the keyframe
// poses and the yaw of w -> peer sphere requested around the peer keyframe -> offset
// estimated -> GICP -> verification -> T12 or "no overlap".
// This file fetches, cuts and fits; core/verify/ judges every fit and decides. It wants a
// second, independent opinion: another candidate that agrees, or, for a lone passing one,
// a fit where its T12 predicts more overlap (one more peer sphere, new data only). The
// 25 m refinement comes last and never decides.
#pragma once

#include "core/candidates/candidates.hpp"
#include "core/descriptor/descriptor.hpp"
#include "core/registration/coarse.hpp"
#include "core/registration/gicp.hpp"
#include "core/submap/voxel.hpp"
#include "core/verify/verify.hpp"

#include <functional>
#include <optional>
#include <string>

namespace frame {

struct SphereConfig {
  double r = 10.0;        // sphere radius (m) around each matched keyframe
  double voxel_m = 0.25;  // downsampling of both spheres before registration
  // Final refinement of the accepted T12 on larger, coarser spheres: a 10 m sphere pins
  // the rotation to ~0.3 deg, which is 0.5 m at 100 m from the keyframe. One fit at one
  // voxel size depended on that size more than it should, and the best size differs by
  // map: balm (20 frames) wants coarse voxels (0.3-0.4 m 0.16 deg, 0.5 m 0.08, 0.7 m
  // 0.06 deg mean), the simulated mine (exact truth) fine ones (0.6 m put one pair 0.5 m /
  // 0.48 deg off, 0.03 m before refinement). So it is fitted at each size of a ladder
  // around refine_voxel_m (refine_voxels(): x 1/sqrt 2, 1, sqrt 2) and the fits within
  // the agreement bounds of the sphere result are averaged; MergeOutcome::refinement
  // reports their spread. A narrower ladder (x 2^-1/4 .. 2^1/4) brought balm to 17/20
  // within 0.20 m / 1 deg (0.10 deg median). 0 disables it.
  double refine_r = 25.0;
  double refine_voxel_m = 0.5;
};

// The merge's GICP stops at 1 mm / 1e-4 rad updates, or after 20 iterations: far finer
// than verification and the 20 m refinement resolve, and on balm merge_total drops from
// 432 to 321 ms (mean over 20 seeds, same 17/20 recovered).
inline GicpConfig merge_gicp_defaults() {
  GicpConfig c;
  c.max_iterations = 20;
  c.rotation_eps_rad = 1e-4;
  c.translation_eps_m = 1e-3;
  return c;
}

struct MergeConfig {
  DescriptorConfig descriptor;
  CandidateConfig candidates;
  SphereConfig sphere;
  CoarseConfig coarse;
  GicpConfig gicp = merge_gicp_defaults();
  VerifyConfig verify;
};

// One robot's side: its keyframe descriptors and its accumulated map.
struct RobotMap {
  std::vector<KeyframeDescriptor> keyframes;
  VoxelMap map{0.1};
};

// Asks the peer for the points of its map within r of its keyframe `peer_keyframe`, in the
// peer's map frame. nullopt when the peer did not answer (the candidate is then skipped).
using SphereRequest = std::function<std::optional<Cloud>(int peer_keyframe, double r)>;

// The peer's w of its keyframe `peer_keyframe`, for descriptors that came without it (the
// daemon: w travels with the keyframe's sphere, transport/descriptor_wire.hpp, so it is at
// hand once the sphere is). nullopt: none (the candidate is then skipped). Not set: the
// peer descriptors hold their w.
using PeerWRequest = std::function<std::optional<std::vector<float>>(int peer_keyframe)>;

// Asked between the merge's steps: before each candidate, each GICP fit of a candidate,
// each confirmation and the refinement. True ends the merge there with
// MergeStatus::Cancelled: a daemon that stops must not wait for the rest of a merge, which
// takes seconds on a loaded CPU, while one step takes a fraction of one. Not set: never
// cancelled.
using MergeCancelled = std::function<bool()>;

// Cancelled: the merge was stopped before it decided (MergeCancelled). It says nothing
// about the maps: not a result, never published nor stored as "no overlap".
enum class MergeStatus { Merged, NoOverlap, Cancelled };

struct MergeMatch {
  int own_keyframe = -1;
  int peer_keyframe = -1;
  double descriptor_distance = 0.0;
  double yaw_deg = 0.0;
};

struct MergeTiming {
  double query_ms = 0.0;
  double registration_ms = 0.0;  // spheres + offset + GICP + verification
  double total_ms = 0.0;         // the paper's TIME: descriptors in memory -> T12
  // registration_ms by stage, so that a profile of a merge needs no instrumented build:
  double candidates_ms = 0.0;     // candidate fits: spheres, offset search, basin + GICP, checks
  double confirmations_ms = 0.0;  // predicted confirmations of a lead
  double refinement_ms = 0.0;     // the larger-sphere refinement of the accepted T12
  double context_ms = 0.0;        // context fits of contested leads (VerifyConfig::context)
  // Of refinement_ms, the clouds: spheres cut and downsampled, covariances and k-d trees
  // (the rest is the fits themselves).
  double refinement_prepare_ms = 0.0;
};

// The final refinement of an accepted T12 (SphereConfig::refine_*).
struct Refinement {
  Pose T_own_peer = Pose::Identity();  // the mean of the fits used, else the sphere result
  int fits = 0;                        // voxel sizes fitted
  int used = 0;                        // of those, within the agreement bounds of the sphere result
  double spread_m = 0.0;               // largest distance of a fit used from the mean, at the peer keyframe
  double spread_deg = 0.0;             // largest rotation of a fit used from the mean
  // The fit at the finest size: the peer's points at that size, and of those the ones fitted
  // (its source is thinned; merge.cpp, thins_refinement_source()). 0 when not fitted.
  size_t finest_peer_points = 0;
  size_t finest_source_points = 0;
};

// The voxel sizes the refinement fits at: refine_voxel_m / sqrt(2), refine_voxel_m,
// refine_voxel_m * sqrt(2) (none when 0).
std::vector<double> refine_voxels(const SphereConfig& sphere);

struct MergeOutcome {
  MergeStatus status = MergeStatus::NoOverlap;
  Pose T_own_peer = Pose::Identity();  // maps peer-map points into the own map
  MergeMatch match;
  Quality quality;               // of the accepted fit (no overlap: of the closest one)
  MergeTiming timing;
  size_t own_sphere_points = 0;
  size_t peer_sphere_points = 0;
  size_t submap_bytes = 0;       // bytes of the peer spheres that were requested
  int candidates_tried = 0;
  Refinement refinement;         // of the accepted T12 (T_own_peer is its result)
  Decision decision;             // why merged or not (core/verify); indices into `hypotheses`
  std::vector<Hypothesis> hypotheses;  // every fit judged (candidates and confirmations)
};

MergeOutcome merge_maps(const RobotMap& own, const std::vector<KeyframeDescriptor>& peer,
                        const SphereRequest& peer_sphere, const DescriptorBackend& backend,
                        const MergeConfig& config, const PeerWRequest& peer_w = {},
                        const MergeCancelled& cancelled = {});

// T0 = L_own(k_i) * Rz(dtheta) * inv(L_peer(k_j)), with L the levelled keyframe frames.
// With identity keyframe orientations this is the paper's [Rz(dtheta) | p1 - p2].
Pose initial_transform(const Pose& T_own_kf, const Pose& T_peer_kf, double yaw_rad);

const char* to_string(MergeStatus s);

}  // namespace frame
