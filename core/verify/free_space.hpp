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
  size_t collisions = 0;  // of those, mapped within clearance of an own map point (and not grazes)
  size_t grazes = 0;      // collisions forgiven by PathBend (0 without one)
};

// One point sampled along the peer path, in the peer map frame.
struct PathSample {
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  double arc_m = 0.0;  // distance along the path from its first keyframe (gaps included)
};

// The points check_peer_path() tests, in path order (the same sampling).
std::vector<PathSample> sample_peer_path(const std::vector<Eigen::Vector3d>& peer_path, double step_m = 0.1,
                                         double max_gap_m = 5.0);

// Drifted maps bend: a right local fit holds near its site, and the peer path D m away may
// lie off the own map by up to m_per_m x D (capped at max_m). A collision there is a graze,
// not counted, when the stretch of path around it (window_m either side, along the path),
// moved as one piece by at most that much across the path, keeps clear: a path that drifted
// onto a wall can be moved off it, one that crosses a wall cannot (a crossing continues on
// both sides of the wall, and window_m is more than max_m, so sliding along it does not
// clear it either). m_per_m 0: every collision counts (the rigid check).
struct PathBend {
  Eigen::Vector3d site = Eigen::Vector3d::Zero();  // the fit's peer site, peer map frame
  double m_per_m = 0.0;
  double max_m = 0.0;
  double window_m = 1.0;
};

// peer_path: the peer's keyframe positions in keyframe order, in the peer map frame.
// Consecutive positions closer than max_gap_m are joined and sampled every step_m (a
// robot moves between keyframes); farther ones (a gap in the keyframes) are not.
// Once more than stop_after collisions count, the rest are counted without the graze test
// (the verdict needs only to know the limit is exceeded; the test costs a few hundred
// voxel look-ups a collision).
PathCheck check_peer_path(const VoxelMap& own, const std::vector<Eigen::Vector3d>& peer_path,
                          const Pose& T_own_peer, double clearance_m, double step_m = 0.1,
                          double max_gap_m = 5.0);
PathCheck check_peer_path(const VoxelMap& own, const std::vector<Eigen::Vector3d>& peer_path,
                          const Pose& T_own_peer, double clearance_m, const PathBend& bend, size_t stop_after,
                          double step_m = 0.1, double max_gap_m = 5.0);

}  // namespace frame
