// Generalized ICP (Segal et al. 2009) on two point clouds, written for speed:
// k-nearest covariances with plane regularisation, Levenberg-Marquardt on SE(3), and an
// OpenMP parallel reduction of the normal equations.
#pragma once

#include "core/common/types.hpp"

#include <Eigen/Core>
#include <memory>
#include <vector>

namespace frame {

struct GicpConfig {
  int k_neighbors = 20;               // neighbours for each point's covariance
  double plane_eps = 1e-3;            // covariance eigenvalues become (eps, 1, 1)
  double max_correspondence_m = 1.0;  // a source point farther than this is an outlier
  int max_iterations = 40;
  double rotation_eps_rad = 1e-5;     // convergence: update smaller than these
  double translation_eps_m = 1e-4;
  int threads = 0;                    // 0 = OpenMP default
  // A point that moved less than half the gap between its nearest and second nearest target
  // point since its last search keeps its correspondence without a search: the same
  // correspondences, so the same result. Off only to check that.
  bool reuse_correspondences = true;
  // A point whose search ball lies within the k nearest neighbours' ball of its last
  // correspondence (kept from that point's covariance) is searched among those k: the same
  // nearest and second nearest as the k-d tree, without its descent. Off only to check that.
  bool neighbor_list_search = true;
};

// A cloud prepared for GICP: points, per-point regularised covariances and a k-d tree.
// Build once and reuse: the own sphere is the target of several candidates. The kNN
// covariances are computed on first use, cell by cell of the neighbour grid, the first time
// a fit pairs a point of the cell (the same values as all at once): a fit between partly
// overlapping spheres never needs many of them.
struct GicpCloud;
struct GicpCloudDeleter { void operator()(GicpCloud*) const; };
using GicpCloudPtr = std::unique_ptr<GicpCloud, GicpCloudDeleter>;

// Non-finite points are dropped. Uses config.k_neighbors, plane_eps and threads.
GicpCloudPtr prepare_gicp_cloud(const Cloud& points, const GicpConfig& config);
// The same with the covariances from voxel moments (estimate_covariances_from_moments), for
// a cloud downsampled to voxel_m: no k nearest neighbour search.
GicpCloudPtr prepare_gicp_cloud_from_moments(const Cloud& points, double voxel_m, const GicpConfig& config);
size_t gicp_cloud_size(const GicpCloud& cloud);
// Both clouds of one fit, prepared side by side when 2-3 threads are given (the serial tree
// build of one overlaps the other's), else one after the other: the same clouds either way.
struct GicpCloudPair {
  GicpCloudPtr target, source;
};
GicpCloudPair prepare_gicp_pair(const Cloud& target, const Cloud& source, const GicpConfig& config);
// Its points (stored in the k-d tree's leaf order, not the input's) and their covariances
// (all computed first: not thread-safe against a fit on the same cloud), for tests.
const Cloud& gicp_cloud_points(const GicpCloud& cloud);
const std::vector<Eigen::Matrix3f>& gicp_cloud_covariances(const GicpCloud& cloud);
// Whether every covariance of the cloud has been computed.
bool gicp_cloud_covariances_complete(const GicpCloud& cloud);

struct GicpResult {
  Pose T_target_source = Pose::Identity();
  bool converged = false;             // the update fell below the epsilons (or could not
                                      // lower the cost any more) within max_iterations
  int iterations = 0;
  size_t searches = 0;                // correspondence searches made
  size_t list_searches = 0;           // of those, answered from a neighbour list, not the k-d tree
  size_t inliers = 0;                 // source points with a correspondence at the end
  double inlier_ratio = 0.0;          // inliers / source size
  double rmse_m = 0.0;                // Euclidean RMSE over inliers
  double fitness = 0.0;               // mean squared Euclidean distance over inliers (m^2)
  // Final Gauss-Newton Hessian J^T M J summed over inliers, twist order (rotation,
  // translation), perturbation on the right: T * exp(xi), i.e. in the source frame.
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  // Smallest eigenvalue of H's translation block (H.bottomRightCorner<3,3>()) divided by
  // inliers: the information a point gives, on average, along the worst-constrained
  // direction. With plane_eps = 1e-3 a point on a plane gives about 1/(2 eps) = 500 along its
  // normal and about 0.5 along the plane, so a room with walls facing every way scores tens
  // to hundreds, a straight tunnel (no point's normal along its axis) about 0.5.
  // Rotation-invariant: the eigenvalues do not depend on the frame the block is taken in.
  double min_eigenvalue = 0.0;
};

GicpResult align_gicp(const GicpCloud& target, const GicpCloud& source, const Pose& T_init,
                      const GicpConfig& config);

// Convenience: prepares both clouds and aligns them.
GicpResult align_gicp(const Cloud& target, const Cloud& source, const Pose& T_init,
                      const GicpConfig& config);

}  // namespace frame
