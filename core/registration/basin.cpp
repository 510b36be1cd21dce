#include "core/registration/basin.hpp"

#include "core/submap/voxel.hpp"

#include <algorithm>

namespace frame {

namespace {
// Fewer points than this at the coarse voxel: too little structure for the coarse fit to
// be better than its start.
constexpr size_t kMinBasinPoints = 50;
}  // namespace

BasinAlign::BasinAlign(const Cloud& target, const Cloud& source, const GicpConfig& config) : config_(config) {
  // Correspondences up to two coarse voxels: one voxel of displacement is then well inside.
  config_.max_correspondence_m = std::max(config.max_correspondence_m, 2.0 * kBasinVoxelM);
  target_ = prepare_gicp_cloud(voxel_downsample(target, kBasinVoxelM), config_);
  source_ = prepare_gicp_cloud(voxel_downsample(source, kBasinVoxelM), config_);
}

Pose BasinAlign::operator()(const Pose& start) const {
  if (gicp_cloud_size(*target_) < kMinBasinPoints || gicp_cloud_size(*source_) < kMinBasinPoints) return start;
  return align_gicp(*target_, *source_, start, config_).T_target_source;
}

}  // namespace frame
