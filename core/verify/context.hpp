// The context fit: a 10 m sphere cannot tell a tunnel's place from the same tunnel slid
// along its axis, turned end for end or turned onto a crossing tunnel; the wider
// surroundings can (its bends, its ends, its side passages). When disagreeing transforms
// pass, the lead of each is fitted again from its own T12 on wider spheres around its
// keyframes (core/pipeline/merge.cpp, context_fit()); this is what that fit measured.
// The rule that uses it (Rule::context) is core/verify/verify.hpp's.
#pragma once

#include "core/common/types.hpp"

#include <cstddef>

namespace frame {

// The status of a hypothesis' context fit. not_fitted: never asked for, or the wide
// spheres were missing or too small (the peer did not answer): it says nothing.
enum class ContextStatus { not_fitted, passed, failed };

struct ContextFit {
  bool asked = false;               // the merge loop tried it (once a hypothesis)
  bool fitted = false;              // ... and both wide spheres were there to fit
  double r_m = 0.0;                 // the spheres' radius
  double voxel_m = 0.0;             // both spheres downsampled to this
  Pose T_own_peer = Pose::Identity();  // the wide fit's result, from the hypothesis' T12
  // How far the wide fit moved the hypothesis' T12: at the peer site, and the rotation.
  // A T12 that the surroundings do not hold is pulled away from (or off) the place.
  double moved_m = 0.0;
  double moved_deg = 0.0;
  double rmse_m = 0.0;              // GICP RMS distance over its correspondences
  // Peer points within the inlier distance of an own point, over those inside the own
  // wide sphere (core/verify/overlap.hpp), and their RMS distance to the own surface.
  double common_inlier_ratio = 0.0;
  double surface_rms_m = 0.0;
  double min_eigenvalue = 0.0;      // GICP Hessian's smallest eigenvalue per inlier
  size_t path_collisions = 0;       // the peer path under the wide fit's T12 (free_space.hpp)
  size_t own_points = 0, peer_points = 0;
};

}  // namespace frame
