// A GICP at a coarse voxel before the fine one. The offset search (coarse.hpp) lands within
// about its finest voxel (0.25 m) when it finds the place, but 0.5-4 m off where a tunnel is
// nearly uniform along its axis; GICP at the sphere voxel (0.25 m) with its 1 m
// correspondence distance does not recover from there. On both spheres downsampled to
// kBasinVoxelM (fewer, smoother surfaces, each correspondence spanning more of them) GICP
// converges from farther, and its result starts the fine fit.
#pragma once

#include "core/common/types.hpp"
#include "core/registration/gicp.hpp"

namespace frame {

// 0.5 m: on balm-far candidates (49 fits at the right place, keyframes 4-12 m apart) it
// brought 3 fits from 0.26-1.65 m to within 0.2 m / 1 deg and moved none of the good ones
// away; it costs about a third more GICP time per fit. A 1 m step before it merged one
// balm-far case fewer (scoreboard seed 20261215), so the ladder has one rung.
constexpr double kBasinVoxelM = 0.5;

// One side of a basin fit: `points` (any voxel finer than kBasinVoxelM) downsampled to
// kBasinVoxelM and prepared for GICP. A merge prepares each of its spheres once: the own
// sphere of a keyframe is the target of every candidate at that keyframe.
GicpCloudPtr prepare_basin_cloud(const Cloud& points, const GicpConfig& config);

class BasinAlign {
 public:
  // Both clouds as prepared for the fine fit (any voxel finer than kBasinVoxelM).
  BasinAlign(const Cloud& target, const Cloud& source, const GicpConfig& config);
  // Both sides from prepare_basin_cloud (with the same config's k_neighbors, plane_eps and
  // threads); not copied, so they must outlive this object. Same fits as the constructor above.
  BasinAlign(const GicpCloud& target, const GicpCloud& source, const GicpConfig& config);
  // The coarse GICP's T_target_source from `start`; `start` itself when a side has too few
  // points at the coarse voxel to fit.
  Pose operator()(const Pose& start) const;

 private:
  GicpConfig config_;
  GicpCloudPtr owned_target_, owned_source_;  // set by the constructor that prepares them
  const GicpCloud* target_ = nullptr;
  const GicpCloud* source_ = nullptr;
};

}  // namespace frame
