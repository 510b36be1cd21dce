// Per-point covariances for GICP (Segal et al. 2009): the k nearest neighbours give each
// point's local shape; its eigenvalues are replaced by (eps, 1, 1), so every point is a small
// plane patch whatever the sampling density, and the normal direction gets 1/eps weight.
#pragma once

#include "core/common/types.hpp"
#include "core/registration/kdtree.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace frame {

using Covariances = std::vector<Eigen::Matrix3f>;

// Fewer than this many neighbours: no shape to speak of, the covariance is the identity
// (a point that constrains all directions equally weakly).
constexpr size_t kMinCovarianceNeighbors = 5;

// tree must be built on points. threads = 0: OpenMP default.
Covariances estimate_covariances(const Cloud& points, const KdTree& tree, int k, double plane_eps,
                                 int threads);

// Covariances from voxel moments, for a cloud downsampled to voxel_m (about one point a
// voxel of a surface): the points are binned into cells of kMomentCellVoxels(k) voxels, each
// cell keeps the count, sum and sum of outer products of its points, and every point of a
// cell gets the regularised covariance of the 27 cells around it (about k points on a
// plane, as the k nearest neighbours). Moments add, so a block is 27 sums instead of a
// k nearest neighbour search a point: several times cheaper, and the same plane normals
// wherever the surface is flat at the scale of the block. Not the merge's: points near an
// edge or a corner get another normal than their kNN one, and the balm refinement lost
// accuracy with it; bench_gicp compares both against PCL on the KITTI pairs.
Covariances estimate_covariances_from_moments(const Cloud& points, double voxel_m, int k, double plane_eps);

// The cell edge, in voxels, whose 3 x 3 block of a plane holds about k points:
// 9 (edge / voxel)^2 = k.
inline double moment_cell_voxels(int k) { return std::sqrt(static_cast<double>(std::max(k, 1)) / 9.0); }

// One point's regularised covariance from its neighbours (exposed for tests).
Eigen::Matrix3f regularized_covariance(const Cloud& points, const uint32_t* neighbors, size_t n,
                                       double plane_eps);

// A covariance's eigenvalues replaced by (eps, 1, 1), its eigenvectors kept, from the
// smallest eigenvector alone (closed form, no iterative solver).
Eigen::Matrix3f regularize(const Eigen::Matrix3d& C, double plane_eps);

// The same from a full eigen-decomposition (Eigen's iterative solver): the plain
// computation regularize() is tested against.
Eigen::Matrix3f regularize_by_eigendecomposition(const Eigen::Matrix3d& C, double plane_eps);

// The unit eigenvector of a symmetric 3 x 3 matrix's smallest eigenvalue (the normal of a
// plane's covariance); only its upper triangle is read. Where that eigenvalue is repeated,
// some unit vector of its eigenspace; unit x for a multiple of the identity (and for zero
// or non-finite input).
Eigen::Vector3d smallest_eigenvector(const Eigen::Matrix3d& C);

// A covariance whose eigenvalues spread less than this (p^2, the mean squared deviation of
// its eigenvalues from their mean, relative to its largest coefficient squared) is
// isotropic: double rounding of an exact multiple of the identity is about 1e-32.
constexpr double kIsotropicP2 = 1e-24;
// Two rows of C - lambda I (C scaled to a largest coefficient of 1) whose cross product is
// below this times the product of their lengths are parallel for smallest_eigenvector():
// double rounding of the cross product is about 1e-16 of that product, so a direction from
// it is good to 1e-16 / this = 1e-8 rad.
constexpr double kParallelRowsSin = 1e-8;

}  // namespace frame
