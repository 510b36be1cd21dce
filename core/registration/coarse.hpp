// Offset estimation before GICP. Matched keyframes of robots that did not drive the same
// line are metres apart, which puts T0's translation outside GICP's basin. A search over
// translations (and a few yaws) around T0 scores how many peer-sphere voxels land on
// occupied own-sphere voxels, coarse to fine, and hands GICP a start inside its basin.
#pragma once

#include "core/common/types.hpp"

namespace frame {

struct CoarseConfig {
  double search_xy_m = 8.0;     // half-width of the translation search in x and y
  double search_z_m = 1.5;      // half-width in z
  double yaw_search_deg = 6.0;  // half-width of the yaw search around the descriptor's yaw
  double yaw_step_deg = 2.0;
  double voxel_m = 0.5;         // occupancy resolution of the coarsest level
  int max_source_points = 1500; // source points scored per hypothesis
};

struct CoarseResult {
  Pose T_target_source = Pose::Identity();
  double score = 0.0;           // fraction of source points landing on target occupancy
};

CoarseResult estimate_offset(const Cloud& target, const Cloud& source, const Pose& T_init,
                             const CoarseConfig& config);

}  // namespace frame
