// The peer robot moved through free space: under a right T12 its path, mapped into the
// own map, keeps clear of the own surfaces. A look-alike junction fitted at 90 deg, or a
// corridor grid shifted by a period where its links differ, sends the path through own
// walls. The spheres cannot show this (they fit perfectly there); the whole path can, and
// it is already here: the keyframe poses come with the descriptors.
#pragma once

#include "core/common/types.hpp"
#include "core/submap/voxel.hpp"

#include <vector>

namespace frame {

struct PathCheck {
  size_t samples = 0;     // points sampled along the peer path
  size_t collisions = 0;  // of those, mapped within clearance of an own map point
};

// peer_path: the peer's keyframe positions in keyframe order, in the peer map frame.
// Consecutive positions closer than max_gap_m are joined and sampled every step_m (a
// robot moves between keyframes); farther ones (a gap in the keyframes) are not.
PathCheck check_peer_path(const VoxelMap& own, const std::vector<Eigen::Vector3d>& peer_path,
                          const Pose& T_own_peer, double clearance_m, double step_m = 0.1,
                          double max_gap_m = 5.0);

}  // namespace frame
