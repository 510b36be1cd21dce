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

VoxelMap::VoxelMap(const VoxelMap& o) : voxel_(o.voxel_), inv_voxel_(o.inv_voxel_), chunks_(o.chunks_) { reindex(); }

VoxelMap& VoxelMap::operator=(const VoxelMap& o) {
  if (this != &o) {
    voxel_ = o.voxel_, inv_voxel_ = o.inv_voxel_, chunks_ = o.chunks_;
    reindex();
  }
  return *this;
}

void VoxelMap::reindex() {
  voxels_.clear();
  voxels_.reserve(chunks_.size() * 64);
  for (auto& [key, chunk] : chunks_)
    for (uint32_t i = 0; i < chunk.cells.size(); ++i) voxels_[chunk.cells[i].key] = {&chunk, i};
}

void VoxelMap::insert(const Cloud& points_map) {
  constexpr float inv_chunk = 1.0f / kChunkM;
  for (const auto& p : points_map) {
    if (!p.allFinite()) continue;
    auto [it, inserted] = voxels_.try_emplace(voxel_key(p, inv_voxel_), Slot{nullptr, 0});
    if (inserted) {
      Chunk& chunk = chunks_[voxel_key(p, inv_chunk)];
      it->second = {&chunk, static_cast<uint32_t>(chunk.cells.size())};
      chunk.cells.push_back({Eigen::Vector3f::Zero(), 0, it->first});
    }
    Cell& c = it->second.chunk->cells[it->second.index];
    c.sum += p;
    ++c.n;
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
  for (const auto& [key, chunk] : chunks_)
    for (const Cell& c : chunk.cells) out.emplace_back(c.sum / static_cast<float>(c.n));
  return out;
}

Cloud VoxelMap::sphere(const Eigen::Vector3d& center, double r) const {
  const Eigen::Vector3f c = center.cast<float>();
  const float r2 = static_cast<float>(r * r);
  // A centroid lies in its voxel, which may poke one voxel out of its chunk's cube.
  const float reach = static_cast<float>(r + voxel_);
  const int n = static_cast<int>(std::ceil(reach / kChunkM)) + 1;
  constexpr float inv_chunk = 1.0f / kChunkM;
  const Eigen::Vector3f base = (c * inv_chunk).array().floor().matrix() * kChunkM;
  Cloud out;
  for (int dx = -n; dx <= n; ++dx)
    for (int dy = -n; dy <= n; ++dy)
      for (int dz = -n; dz <= n; ++dz) {
        const Eigen::Vector3f lo = base + kChunkM * Eigen::Vector3f(dx, dy, dz);
        // Distance from the centre to the chunk's cube, padded by one voxel.
        const Eigen::Vector3f d = (lo - c).cwiseMax(c - lo - Eigen::Vector3f::Constant(kChunkM)).cwiseMax(0.0f);
        if (d.norm() > reach) continue;
        const auto chunk = chunks_.find(voxel_key(lo + Eigen::Vector3f::Constant(0.5f * kChunkM), inv_chunk));
        if (chunk == chunks_.end()) continue;
        for (const Cell& cell : chunk->second.cells) {
          const Eigen::Vector3f p = cell.sum / static_cast<float>(cell.n);
          if ((p - c).squaredNorm() <= r2) out.push_back(p);
        }
      }
  return out;
}

bool VoxelMap::occupied_near(const Eigen::Vector3f& p, float radius) const {
  const int n = static_cast<int>(std::ceil(radius * inv_voxel_));
  const float r2 = radius * radius;
  for (int dx = -n; dx <= n; ++dx)
    for (int dy = -n; dy <= n; ++dy)
      for (int dz = -n; dz <= n; ++dz) {
        const Eigen::Vector3f q = p + Eigen::Vector3f(dx, dy, dz) * static_cast<float>(voxel_);
        const auto it = voxels_.find(voxel_key(q, inv_voxel_));
        if (it == voxels_.end()) continue;
        const Cell& cell = it->second.chunk->cells[it->second.index];
        if ((cell.sum / static_cast<float>(cell.n) - p).squaredNorm() <= r2) return true;
      }
  return false;
}

}  // namespace frame
