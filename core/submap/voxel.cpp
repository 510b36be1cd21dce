#include "core/submap/voxel.hpp"

#include <stdexcept>

namespace frame {

Cloud voxel_downsample(const Cloud& points, double voxel_m) {
  if (voxel_m <= 0.0) return points;
  VoxelMap grid(voxel_m);
  grid.insert(points);
  return grid.points();
}

VoxelMap::VoxelMap(double voxel_m) : voxel_(voxel_m), inv_voxel_(static_cast<float>(1.0 / voxel_m)) {
  if (!(voxel_m > 0.0)) throw std::invalid_argument("VoxelMap: voxel size must be > 0");
}

void VoxelMap::insert(const Cloud& points_map) {
  voxels_.reserve(voxels_.size() + points_map.size() / 4);
  constexpr float inv_chunk = 1.0f / kChunkM;
  for (const auto& p : points_map) {
    if (!p.allFinite()) continue;
    const uint64_t key = voxel_key(p, inv_voxel_);
    auto [it, inserted] = voxels_.try_emplace(key);
    if (inserted) chunks_[voxel_key(p, inv_chunk)].push_back(key);
    it->second.sum += p;
    ++it->second.n;
  }
}

void VoxelMap::insert(const Cloud& scan, const Pose& T_map_sensor) {
  const Eigen::Matrix3f R = T_map_sensor.linear().cast<float>();
  const Eigen::Vector3f t = T_map_sensor.translation().cast<float>();
  Cloud moved;
  moved.reserve(scan.size());
  for (const auto& p : scan) moved.emplace_back(R * p + t);
  insert(moved);
}

Cloud VoxelMap::points() const {
  Cloud out;
  out.reserve(voxels_.size());
  for (const auto& [key, c] : voxels_) out.emplace_back(c.sum / static_cast<float>(c.n));
  return out;
}

Cloud VoxelMap::sphere(const Eigen::Vector3d& center, double r) const {
  const Eigen::Vector3f c = center.cast<float>();
  const float r2 = static_cast<float>(r * r);
  Cloud out;
  // A centroid may sit up to one voxel outside its chunk's bounds: pad the box by that.
  const float pad = static_cast<float>(r + voxel_) + kChunkM;
  const int n = static_cast<int>(std::ceil(pad / kChunkM));
  constexpr float inv_chunk = 1.0f / kChunkM;
  for (int dx = -n; dx <= n; ++dx)
    for (int dy = -n; dy <= n; ++dy)
      for (int dz = -n; dz <= n; ++dz) {
        const auto chunk = chunks_.find(voxel_key(c + kChunkM * Eigen::Vector3f(dx, dy, dz), inv_chunk));
        if (chunk == chunks_.end()) continue;
        for (const uint64_t key : chunk->second) {
          const Cell& cell = voxels_.find(key)->second;
          const Eigen::Vector3f p = cell.sum / static_cast<float>(cell.n);
          if ((p - c).squaredNorm() <= r2) out.push_back(p);
        }
      }
  return out;
}

}  // namespace frame
