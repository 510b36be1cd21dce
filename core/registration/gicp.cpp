#include "core/registration/gicp.hpp"

#include "core/registration/covariance.hpp"
#include "core/registration/kdtree.hpp"
#include "core/registration/reduction.hpp"
#include "core/registration/se3.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <limits>

namespace frame {

struct GicpCloud {
  Cloud points;
  Covariances covs;
  std::unique_ptr<KdTree> tree;  // on the heap: it points at `points`
};

void GicpCloudDeleter::operator()(GicpCloud* c) const { delete c; }

namespace {

GicpCloudPtr finite_points_and_tree(const Cloud& points) {
  GicpCloudPtr c(new GicpCloud);
  c->points.reserve(points.size());
  for (const auto& p : points)
    if (p.allFinite()) c->points.push_back(p);
  c->tree = std::make_unique<KdTree>(c->points);
  return c;
}

}  // namespace

GicpCloudPtr prepare_gicp_cloud(const Cloud& points, const GicpConfig& config) {
  GicpCloudPtr c = finite_points_and_tree(points);
  c->covs = estimate_covariances(c->points, *c->tree, config.k_neighbors, config.plane_eps,
                                 config.threads);
  return c;
}

GicpCloudPtr prepare_gicp_cloud_from_moments(const Cloud& points, double voxel_m, const GicpConfig& config) {
  GicpCloudPtr c = finite_points_and_tree(points);
  c->covs = estimate_covariances_from_moments(c->points, voxel_m, config.k_neighbors, config.plane_eps);
  return c;
}

size_t gicp_cloud_size(const GicpCloud& cloud) { return cloud.points.size(); }

namespace {

// State of one registration, allocated once and reused by every iteration.
struct Problem {
  const GicpCloud& target;
  const GicpCloud& source;
  float max_sq_dist;
  std::vector<int64_t> correspondence;  // target index of source point i, -1 = none
  // M_i = (C_j + R C_i R^T)^-1 of point i at the last linearisation. The Levenberg-Marquardt
  // trials of that iteration reuse it: it is the inverse of a 3x3 a point a trial otherwise,
  // most of a trial's cost, and the trial only has to tell whether the step lowers the cost
  // of the problem that was linearised (correspondences and weights fixed).
  std::vector<Eigen::Matrix3d> mahalanobis;
  ReductionWorkspace ws;
};

// The GICP factor of source point i with target point j at transform T:
// r = q_j - T p_i, M = (C_j + R C_i R^T)^-1, cost r^T M r, J = dr/dxi for T * exp(xi).
// M is computed and stored for i.
inline void add_factor(Problem& pb, const Eigen::Isometry3d& T, size_t i, int64_t j, LinearSystem& sys) {
  const Eigen::Matrix3d& R = T.linear();
  const Eigen::Vector3d p = pb.source.points[i].cast<double>();
  const Eigen::Vector3d r = pb.target.points[j].cast<double>() - (R * p + T.translation());
  const Eigen::Matrix3d C =
      pb.target.covs[j].cast<double>() + R * pb.source.covs[i].cast<double>() * R.transpose();
  const Eigen::Matrix3d M = C.inverse();
  pb.mahalanobis[i] = M;
  const Eigen::Vector3d Mr = M * r;
  sys.error += r.dot(Mr);
  sys.sq_dist += r.squaredNorm();
  ++sys.inliers;
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = R * skew(p);  // d(-R exp(w) p)/dw = R [p]x
  J.rightCols<3>() = -R;
  const Eigen::Matrix<double, 3, 6> MJ = M * J;
  sys.H.noalias() += J.transpose() * MJ;
  sys.b.noalias() += J.transpose() * Mr;
}

// A bound a little above the squared distance to the last correspondence: the nearest
// point is no farther, and the strict comparison of NearestWithin still admits that one.
constexpr float kBoundSlack = 1.0f + 1e-4f;

// Finds every source point's correspondence at T and builds the normal equations.
// The search radius of a point starts at its last correspondence's distance at T (when
// that is within the outlier distance): the nearest point is no farther, so the result is
// the same as a search over the whole radius, and after the first iterations (steps of
// centimetres) the ball is a few centimetres wide instead of max_correspondence_m, which
// prunes most of the k-d tree's branches.
LinearSystem linearize(Problem& pb, const Eigen::Isometry3d& T) {
  const Eigen::Matrix3f Rf = T.linear().cast<float>();
  const Eigen::Vector3f tf = T.translation().cast<float>();
  return reduce_omp(pb.source.points.size(), pb.ws, [&](size_t i, LinearSystem& sys) {
    const Eigen::Vector3f q = Rf * pb.source.points[i] + tf;
    float bound = pb.max_sq_dist;
    if (const int64_t last = pb.correspondence[i]; last >= 0)
      bound = std::min(bound, kBoundSlack * (pb.target.points[last] - q).squaredNorm() + 1e-12f);
    float d2 = 0.0f;
    const int64_t j = nearest_within(*pb.target.tree, q, bound, &d2);
    pb.correspondence[i] = j;
    if (j >= 0) add_factor(pb, T, i, j, sys);
  });
}

// The cost at T with the correspondences and weights of the last linearisation.
double cost_at(Problem& pb, const Eigen::Isometry3d& T) {
  return reduce_omp(pb.source.points.size(), pb.ws, [&](size_t i, LinearSystem& sys) {
           const int64_t j = pb.correspondence[i];
           if (j < 0) return;
           const Eigen::Vector3d r =
               pb.target.points[j].cast<double>() - T * pb.source.points[i].cast<double>();
           sys.error += r.dot(pb.mahalanobis[i] * r);
         })
      .error;
}

void fill_statistics(const LinearSystem& sys, size_t source_size, GicpResult& out) {
  out.inliers = sys.inliers;
  out.inlier_ratio = source_size ? static_cast<double>(sys.inliers) / source_size : 0.0;
  out.H = sys.H;
  if (sys.inliers == 0) return;
  const double n = static_cast<double>(sys.inliers);
  out.fitness = sys.sq_dist / n;
  out.rmse_m = std::sqrt(out.fitness);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(sys.H.bottomRightCorner<3, 3>());
  out.min_eigenvalue = eig.eigenvalues()(0) / n;
}

constexpr size_t kMinInliers = 6;     // fewer cannot constrain 6 DoF
constexpr int kMaxLambdaTries = 8;    // LM: rejected steps before giving up
constexpr double kInitLambda = 1e-4;  // tiny against H (~500 a point): Gauss-Newton first

}  // namespace

GicpResult align_gicp(const GicpCloud& target, const GicpCloud& source, const Pose& T_init,
                      const GicpConfig& config) {
  GicpResult out;
  out.T_target_source = T_init;
  if (target.points.size() < kMinInliers || source.points.size() < kMinInliers) return out;

  const float max_d = static_cast<float>(config.max_correspondence_m);
  Problem pb{target, source, max_d * max_d, std::vector<int64_t>(source.points.size(), -1),
             std::vector<Eigen::Matrix3d>(source.points.size()), ReductionWorkspace(config.threads)};

  Eigen::Isometry3d T = T_init;
  double lambda = kInitLambda;
  // The statistics come from the last linearisation when it was at T, or when the step
  // taken after it was below the convergence epsilons (1e-4 rad / 1 mm in the merge: far
  // below what the statistics resolve). Only a run that stops on max_iterations pays one
  // more correspondence pass at its final T.
  LinearSystem last;
  bool last_at_T = false;
  for (int it = 0; it < config.max_iterations; ++it) {
    out.iterations = it + 1;
    const LinearSystem sys = linearize(pb, T);
    last = sys;
    last_at_T = true;
    if (sys.inliers < kMinInliers) break;

    // Levenberg-Marquardt: a step is taken only when it lowers the cost (with the
    // correspondences fixed); otherwise the damping grows and the step shrinks.
    bool accepted = false;
    Vector6d delta = Vector6d::Zero();
    for (int tries = 0; tries < kMaxLambdaTries && !accepted; ++tries) {
      const Matrix6d A = sys.H + lambda * Matrix6d::Identity();
      delta = A.ldlt().solve(-sys.b);
      const Eigen::Isometry3d candidate = T * se3_exp(delta);
      if (cost_at(pb, candidate) <= sys.error) {
        T = candidate;
        last_at_T = false;
        // Keep R a rotation: products of exp() drift off SO(3) in the last bits.
        T.linear() = Eigen::Quaterniond(T.linear()).normalized().toRotationMatrix();
        accepted = true;
        lambda = std::max(lambda * 0.1, 1e-10);
      } else {
        lambda *= 10.0;
      }
    }
    // No step lowers the cost: T is a minimum for these correspondences.
    if (!accepted || (delta.head<3>().norm() < config.rotation_eps_rad &&
                      delta.tail<3>().norm() < config.translation_eps_m)) {
      out.converged = true;
      break;
    }
  }

  // Statistics (and H) at the final transform, with its own correspondences.
  fill_statistics(last_at_T || out.converged ? last : linearize(pb, T), source.points.size(), out);
  out.T_target_source = T;
  return out;
}

GicpResult align_gicp(const Cloud& target, const Cloud& source, const Pose& T_init,
                      const GicpConfig& config) {
  const GicpCloudPtr t = prepare_gicp_cloud(target, config);
  const GicpCloudPtr s = prepare_gicp_cloud(source, config);
  return align_gicp(*t, *s, T_init, config);
}

}  // namespace frame
