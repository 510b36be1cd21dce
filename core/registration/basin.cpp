#include "core/registration/basin.hpp"

#include "core/submap/voxel.hpp"

#include <algorithm>

namespace frame {

namespace {
// Fewer points than this at the coarse voxel: too little structure for the coarse fit to
// be better than its start.
constexpr size_t kMinBasinPoints = 50;

// Correspondences up to two coarse voxels: one voxel of displacement is then well inside.
GicpConfig basin_config(const GicpConfig& config) {
  GicpConfig c = config;
  c.max_correspondence_m = std::max(config.max_correspondence_m, 2.0 * kBasinVoxelM);
  return c;
}
}  // namespace

GicpCloudPtr prepare_basin_cloud(const Cloud& points, const GicpConfig& config) {
  return prepare_gicp_cloud(voxel_downsample(points, kBasinVoxelM), config);
}

BasinAlign::BasinAlign(const Cloud& target, const Cloud& source, const GicpConfig& config)
    : config_(basin_config(config)),
      owned_target_(prepare_basin_cloud(target, config_)),
      owned_source_(prepare_basin_cloud(source, config_)),
      target_(owned_target_.get()),
      source_(owned_source_.get()) {}

BasinAlign::BasinAlign(const GicpCloud& target, const GicpCloud& source, const GicpConfig& config)
    : config_(basin_config(config)), target_(&target), source_(&source) {}

Pose BasinAlign::operator()(const Pose& start) const {
  if (gicp_cloud_size(*target_) < kMinBasinPoints || gicp_cloud_size(*source_) < kMinBasinPoints) return start;
  return align_gicp(*target_, *source_, start, config_).T_target_source;
}

}  // namespace frame
