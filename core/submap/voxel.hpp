// Voxel grids: downsampling a cloud, and the robot's accumulated map.
#pragma once

#include "core/common/types.hpp"

#include <cmath>
#include <cstdint>
#include <vector>
#include <unordered_map>

namespace frame {

// Integer voxel coordinates packed in 64 bits (21 bits an axis, +-1e6 voxels).
inline uint64_t voxel_key(const Eigen::Vector3f& p, float inv_voxel) {
  const auto ix = static_cast<int64_t>(std::floor(p.x() * inv_voxel)) + (1 << 20);
  const auto iy = static_cast<int64_t>(std::floor(p.y() * inv_voxel)) + (1 << 20);
  const auto iz = static_cast<int64_t>(std::floor(p.z() * inv_voxel)) + (1 << 20);
  return (static_cast<uint64_t>(ix & 0x1FFFFF) << 42) | (static_cast<uint64_t>(iy & 0x1FFFFF) << 21) |
         static_cast<uint64_t>(iz & 0x1FFFFF);
}

// One point a voxel: the centroid of the points that fell in it.
Cloud voxel_downsample(const Cloud& points, double voxel_m);

// A robot's map: keyframe scans accumulated into a voxel map (centroid a voxel).
// Memory is one entry an occupied voxel, whatever the number of scans.
class VoxelMap {
 public:
  explicit VoxelMap(double voxel_m = 0.1);
  // Copies rebuild the index (it points into the chunks); moves keep it.
  VoxelMap(const VoxelMap& other);
  VoxelMap& operator=(const VoxelMap& other);
  VoxelMap(VoxelMap&&) noexcept = default;
  VoxelMap& operator=(VoxelMap&&) noexcept = default;
  double voxel_size() const { return voxel_; }
  size_t size() const { return voxels_.size(); }

  // Adds points already expressed in the map frame.
  void insert(const Cloud& points_map);
  // Adds a sensor-frame scan at pose T_map_sensor.
  void insert(const Cloud& scan, const Pose& T_map_sensor);

  Cloud points() const;
  // The paper's sphere S: every map point within r of center.
  Cloud sphere(const Eigen::Vector3d& center, double r) const;
  // Whether a map point lies within `radius` of p (radius up to a few voxels: it visits
  // the voxels of the cube around p).
  bool occupied_near(const Eigen::Vector3f& p, float radius) const;

 private:
  struct Cell { Eigen::Vector3f sum = Eigen::Vector3f::Zero(); uint32_t n = 0; uint64_t key = 0; };
  // Voxels are stored by coarse chunk, contiguous: a sphere visits only the chunks it
  // touches, so cutting it costs O(sphere), not O(map), on maps of millions of points.
  struct Chunk { std::vector<Cell> cells; };
  struct Slot { Chunk* chunk; uint32_t index; };
  static constexpr float kChunkM = 4.0f;
  double voxel_;
  float inv_voxel_;
  std::unordered_map<uint64_t, Slot> voxels_;   // voxel key -> its cell
  std::unordered_map<uint64_t, Chunk> chunks_;  // node-based: Chunk addresses are stable
  void reindex();
};

}  // namespace frame
