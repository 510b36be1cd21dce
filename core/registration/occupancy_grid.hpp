// A dense occupancy grid for the offset search: one byte a voxel over a bounding box, so a
// hypothesis is scored with integer lookups, and a row of translations along x is a
// contiguous run of bytes (the search adds whole rows at once).
//
// Each voxel holds what a source point landing in it says about the hypothesis:
//   kOccupied    a target point is in the voxel                         +2
//   kNear        one of its 26 neighbours is occupied                   +1
//   kFree        no target point within one voxel, in the known region:
//                the target would have seen a surface here              -2
//   kUnknown     outside the target's sphere, or far from any target data  0
// Without kFree, the best score goes to the hypothesis that puts the two spheres' supports on
// top of each other (floors and ceilings hit whatever the x-y shift), i.e. back to T0. And
// kFree must stop at the target sphere's boundary: beyond it the target kept no points, and
// penalising the source's points there pulls the source sphere onto the target's, again T0.
#pragma once

#include "core/common/types.hpp"

#include <cstdint>
#include <vector>

namespace frame {

constexpr int8_t kOccupied = 2;
constexpr int8_t kNear = 1;
constexpr int8_t kUnknown = 0;
constexpr int8_t kFree = -2;

struct OccupancyGrid {
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();  // corner of voxel (0, 0, 0)
  float voxel = 1.0f;
  float inv_voxel = 1.0f;
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();
  std::vector<int8_t> cells;

  int64_t index(int x, int y, int z) const {
    return (static_cast<int64_t>(z) * dims.y() + y) * dims.x() + x;
  }
  Eigen::Vector3i cell_of(const Eigen::Vector3f& p) const {
    return ((p - origin) * inv_voxel).array().floor().cast<int>();
  }
  bool inside(const Eigen::Vector3i& c) const {
    return (c.array() >= 0).all() && (c.array() < dims.array()).all();
  }
};

// Where the target's data says anything: within known_r of known_center (the sphere the
// target was cut from: beyond it nothing was kept, so nothing is known), and within about
// support_m of a target point (occlusions). known_r <= 0: no sphere bound.
struct KnownRegion {
  float support_m = 0.0f;  // <= 0: no kFree voxel at all
  Eigen::Vector3f center = Eigen::Vector3f::Zero();
  float known_r = 0.0f;
};

// Grid over the points' bounding box grown by pad_cells voxels on every side. Voxels in the
// known region that are neither occupied nor near are kFree, the others kUnknown. Returns an
// empty grid (dims zero) when it would exceed max_cells.
OccupancyGrid build_occupancy(const Cloud& points, float voxel, const Eigen::Vector3i& pad_cells,
                              const KnownRegion& known, int64_t max_cells);

}  // namespace frame
