// Per-point covariances for GICP (Segal et al. 2009): the k nearest neighbours give each
// point's local shape; its eigenvalues are replaced by (eps, 1, 1), so every point is a small
// plane patch whatever the sampling density, and the normal direction gets 1/eps weight.
#pragma once

#include "core/common/types.hpp"
#include "core/registration/kdtree.hpp"

#include <vector>

namespace frame {

using Covariances = std::vector<Eigen::Matrix3f>;

// Fewer than this many neighbours: no shape to speak of, the covariance is the identity
// (a point that constrains all directions equally weakly).
constexpr size_t kMinCovarianceNeighbors = 5;

// tree must be built on points. threads = 0: OpenMP default.
Covariances estimate_covariances(const Cloud& points, const KdTree& tree, int k, double plane_eps,
                                 int threads);

// One point's regularised covariance from its neighbours (exposed for tests).
Eigen::Matrix3f regularized_covariance(const Cloud& points, const uint32_t* neighbors, size_t n,
                                       double plane_eps);

}  // namespace frame
