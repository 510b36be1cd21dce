// The baseline to beat: PCL's GICP set up like ours (same neighbourhoods, outlier distance,
// iterations and convergence thresholds). Header-only so that PCL's registration headers
// stay in the files that compare against it: bench/bench_gicp.cpp,
// tests/test_registration_kitti.cpp and bench/bench_reference.cpp.
#pragma once

#include "core/common/types.hpp"
#include "core/registration/gicp.hpp"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/gicp.h>

namespace frame::baseline {

using PclCloud = pcl::PointCloud<pcl::PointXYZ>;

inline PclCloud::Ptr to_pcl(const Cloud& c) {
  PclCloud::Ptr out(new PclCloud);
  out->reserve(c.size());
  for (const auto& p : c) out->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  return out;
}

// T_target_source from identity.
inline Pose pcl_gicp(const PclCloud::Ptr& target, const PclCloud::Ptr& source, const GicpConfig& c) {
  pcl::GeneralizedIterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> gicp;
  gicp.setCorrespondenceRandomness(c.k_neighbors);
  gicp.setMaxCorrespondenceDistance(c.max_correspondence_m);
  gicp.setMaximumIterations(c.max_iterations);
  gicp.setTransformationEpsilon(c.translation_eps_m);
  gicp.setRotationEpsilon(c.rotation_eps_rad);
  gicp.setInputTarget(target);
  gicp.setInputSource(source);
  PclCloud aligned;
  gicp.align(aligned, Eigen::Matrix4f::Identity());
  Pose T;
  T.matrix() = gicp.getFinalTransformation().cast<double>();
  return T;
}

}  // namespace frame::baseline
