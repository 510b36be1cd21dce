#include "core/registration/covariance.hpp"

#include "core/common/thread_policy.hpp"

#include <Eigen/Eigenvalues>
#include <omp.h>

#include <algorithm>

namespace frame {

Eigen::Matrix3f regularized_covariance(const Cloud& points, const uint32_t* neighbors, size_t n,
                                       double plane_eps) {
  if (n < kMinCovarianceNeighbors) return Eigen::Matrix3f::Identity();
  // Centred two-pass sums in double: the one-pass form loses the small (normal) eigenvalue
  // to cancellation at map coordinates of hundreds of metres.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) mean += points[neighbors[i]].cast<double>();
  mean /= static_cast<double>(n);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d d = points[neighbors[i]].cast<double>() - mean;
    C.noalias() += d * d.transpose();
  }
  C /= static_cast<double>(n);
  // The closed form is several times faster than the iterative solver and accurate enough:
  // only the eigenvectors are kept, and the normal's eigenvalue is well separated on a plane.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(C);
  const Eigen::Vector3d values(plane_eps, 1.0, 1.0);  // ascending, like Eigen's eigenvalues
  const Eigen::Matrix3d& V = eig.eigenvectors();
  return (V * values.asDiagonal() * V.transpose()).cast<float>();
}

Covariances estimate_covariances(const Cloud& points, const KdTree& tree, int k, double plane_eps,
                                 int threads) {
  Covariances covs(points.size());
  const size_t kk = static_cast<size_t>(std::max(k, 1));
  const int nt = threads_or_default(threads);
#pragma omp parallel num_threads(nt)
  {
    // One neighbour buffer a thread, allocated once.
    std::vector<uint32_t> idx(kk);
    std::vector<float> d2(kk);
    // Points are visited in the tree's leaf order: consecutive queries then walk the same
    // branches and leaves, which stay in cache.
    const auto& order = tree.index.vAcc;
#pragma omp for schedule(static)
    for (int64_t o = 0; o < static_cast<int64_t>(order.size()); ++o) {
      const uint32_t i = order[o];
      const size_t n = knn(tree, points[i], kk, idx.data(), d2.data());
      covs[i] = regularized_covariance(points, idx.data(), n, plane_eps);
    }
  }
  return covs;
}

}  // namespace frame
