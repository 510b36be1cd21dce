// Offset estimation before GICP. Matched keyframes of robots that did not drive the same
// line are metres apart, which puts T0's translation outside GICP's basin. A search over
// translations (and a few yaws) around T0 scores how many source points land on occupied
// target voxels, coarse to fine, and hands GICP a start inside its basin.
#pragma once

#include "core/common/types.hpp"
#include "core/registration/occupancy_grid.hpp"

#include <deque>

namespace frame {

// Defaults for matched keyframes up to ~6 m apart. Their yaw from w is then often 10-20
// deg off (w is centred on a keyframe; seen from a point metres away the walls sit at other
// bearings), so the yaw search is +-20 deg: on balm-far candidates (49 fits at the right
// place) the search then lands within 0.5 m in 16 against 13 at +-6 deg, for 1.7x its time.
// A 12 m window found no more; a 1 m coarsest level with 4 deg steps cost less but picked
// a wrong yaw peak in the synthetic hall.
struct CoarseConfig {
  double search_xy_m = 8.0;     // half-width of the translation search in x and y
  double search_z_m = 1.5;      // half-width in z
  double yaw_search_deg = 20.0; // half-width of the yaw search around the descriptor's yaw
  double yaw_step_deg = 2.0;    // at the coarsest level; each finer level halves it
  double voxel_m = 0.5;         // occupancy resolution of the coarsest level; each finer
                                // level halves it (0.5, 0.25 with levels = 2)
  int levels = 2;
  double support_m = 2.0;       // a source point in target-free space (no target point
                                // within a voxel, but target data within about this) costs
                                // as much as a hit earns; farther from target data: neutral
  int candidates = 6;           // peaks of the coarsest level refined at the finer ones
  int max_source_points = 1500; // source points scored per hypothesis at the finest level
                                // (half as many at each coarser level)
  int threads = 0;              // 0 = OpenMP default
};

struct CoarseResult {
  Pose T_target_source = Pose::Identity();
  // Fraction of the finest level's source sample within one finest voxel of a target point
  // (an occupied voxel or one of its 26 neighbours) at T_target_source.
  double score = 0.0;
  // The same for the best hypothesis more than 1 m or 2 coarse yaw steps from the winner
  // (0 if none): close to score means the place is ambiguous (a self-similar tunnel).
  double second_score = 0.0;
  int hypotheses = 0;           // hypotheses scored over all levels
  int grids_reused = 0;         // level grids taken from the CoarseTarget, not rebuilt
};

// The sphere the target cloud was cut from (target frame): beyond it the target kept no
// points, so a source point landing there is neither a hit nor a miss. r <= 0: unknown,
// estimated from the target's bounding box (its centre, and the farthest point from it).
struct SphereRegion {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double r = 0.0;
};

// The target side of the offset search, kept for every source searched against it: the
// merge searches each yaw peak of each candidate on an own keyframe against the same own
// sphere. A level's grid is built over the target points the source can reach, so it
// depends on the source only where that crop drops target points; where it keeps them all,
// the grid is the one over the whole target, built on first use and kept here.
struct CoarseTarget {
  Cloud points;          // the target's finite points, in their order
  SphereRegion sphere;   // the one given, or the points' bounding sphere
  CoarseConfig config;   // the search run against it (its grids depend on it)
  struct Level {
    float voxel = 0.0f;
    Eigen::Vector3i window = Eigen::Vector3i::Zero();
    OccupancyGrid grid;
  };
  std::deque<Level> grids;  // over all of `points`, by voxel and search window (a deque:
                            // a level in use stays put while another is added)
};

CoarseTarget prepare_coarse_target(const Cloud& target, const CoarseConfig& config,
                                   const SphereRegion& target_sphere = SphereRegion());

// T_init: p_target = T_init * p_source, the initial transform T0. Both clouds in their own
// map frames, gravity-aligned (the yaw search turns about the target's z axis). Builds the
// target's whole-cloud grids into `target` on first use (not safe to call concurrently on
// one CoarseTarget); the result is the same as from a freshly prepared one.
CoarseResult estimate_offset(CoarseTarget& target, const Cloud& source, const Pose& T_init);

// The same for a target searched once.
CoarseResult estimate_offset(const Cloud& target, const Cloud& source, const Pose& T_init,
                             const CoarseConfig& config,
                             const SphereRegion& target_sphere = SphereRegion());

}  // namespace frame
