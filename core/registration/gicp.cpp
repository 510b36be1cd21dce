#include "core/registration/gicp.hpp"

#include "core/common/thread_policy.hpp"
#include "core/registration/covariance.hpp"
#include "core/registration/grid_knn.hpp"
#include "core/registration/kdtree.hpp"
#include "core/registration/reduction.hpp"
#include "core/registration/se3.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <atomic>
#include <mutex>

namespace frame {

enum CovarianceState : uint8_t { kPending = 0, kWanted = 1, kReady = 2 };

// The covariances a prepared cloud has not computed yet. A fit needs a point's covariance
// only once the point is a correspondence, and two spheres around different keyframes
// share only part of their volume: a third to a half of a 25 m target's points never are.
// They are computed when a fit first pairs the point, in batches (the grid cells of a
// linearisation's new pairs, KnnGrid): the same neighbours, so the same covariance, as the
// eager pass.
struct LazyCovariances {
  Cloud points;                       // the caller's order (the grid's, and the moments')
  std::vector<uint32_t> original_of;  // leaf position -> index into `points`
  std::vector<uint32_t> leaf_of;      // index into `points` -> leaf position
  std::unique_ptr<KnnGrid> grid;      // on `points`, answered through the leaf-order tree
  std::vector<uint8_t> state;         // by leaf position: kPending, kWanted or kReady
  std::vector<uint32_t> cell_pass;    // by grid cell: the last pass that visits it
  uint32_t pass = 0;
  size_t left = 0;                    // points not kReady
  double plane_eps = 0.0;
  std::mutex mutex;                   // fits of several threads against one cloud
};

struct GicpCloud {
  Cloud points;
  Covariances covs;              // by leaf position; see `lazy`
  std::unique_ptr<KdTree> tree;  // on the heap: it points at `points`
  // Set once every covariance is computed (at once for the moment covariances); `lazy` is
  // then emptied but kept, since another thread may be waiting on its mutex.
  mutable std::atomic<bool> complete{false};
  std::unique_ptr<LazyCovariances> lazy;
  // The k nearest neighbours (leaf positions) of every point whose kNN covariance has been
  // computed, kept for the correspondence search (list_search()), and the distance of each
  // one's k-th: every point closer than that is in its list. reach is 0 for a point without
  // a list, +inf when the cloud has at most k points (all listed). Written with the
  // covariance, before any read; not allocated for the moment covariances (no kNN).
  size_t list_k = 0;
  std::unique_ptr<uint32_t[]> neighbors;  // list_k a point, by leaf position
  std::vector<float> reach;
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

// The points and their covariances (where already computed: the moments') in the tree's
// leaf order, and the tree's index list made the identity: a leaf's points are then
// contiguous (a search reads them in one pass instead of gathering them from all over the
// cloud), and a source in this order queries neighbouring points one after the other. The
// nodes hold ranges of that list, so they stay valid. After the covariances: the moment
// grid is anchored at the cloud's first point, so they are computed in the caller's order
// (the same covariance for each point as without the reordering).
// Returns the points in the caller's order and that order (leaf position -> caller index).
void to_leaf_order(GicpCloud& c, Cloud* caller_points = nullptr, std::vector<uint32_t>* caller_index = nullptr) {
  auto& order = c.tree->index.vAcc;
  Cloud points(c.points.size());
  for (size_t i = 0; i < order.size(); ++i) points[i] = c.points[order[i]];
  c.points.swap(points);
  if (!c.covs.empty()) {
    Covariances covs(c.covs.size());
    for (size_t i = 0; i < order.size(); ++i) covs[i] = c.covs[order[i]];
    c.covs.swap(covs);
  }
  if (caller_points) caller_points->swap(points);
  if (caller_index) caller_index->assign(order.begin(), order.end());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<uint32_t>(i);
}

// Computes the covariances of the points for which `need(mark)` calls mark(leaf position)
// (the grid's cells of those points, their other points skipped); nothing once all are
// computed.
template <class Need>
void ensure_covariances(const GicpCloud& c, int threads, Need&& need) {
  if (c.complete.load(std::memory_order_acquire)) return;
  LazyCovariances& lz = *c.lazy;
  std::lock_guard<std::mutex> lock(lz.mutex);
  if (c.complete.load(std::memory_order_relaxed)) return;  // completed while this one waited
  ++lz.pass;
  std::vector<uint32_t> cells;
  size_t wanted = 0;
  need([&](size_t leaf) {
    if (lz.state[leaf] != kPending) return;
    lz.state[leaf] = kWanted;
    ++wanted;
    const uint32_t cell = lz.grid->cell_of(lz.original_of[leaf]);
    if (lz.cell_pass[cell] == lz.pass) return;
    lz.cell_pass[cell] = lz.pass;
    cells.push_back(cell);
  });
  if (cells.empty()) return;
  std::sort(cells.begin(), cells.end());
  GicpCloud& mc = const_cast<GicpCloud&>(c);  // covs: written once a point, before any read
  lz.grid->visit_cells(
      cells.data(), cells.size(), threads, [&](size_t i) { return lz.state[lz.leaf_of[i]] == kWanted; },
      [&](size_t i, const uint32_t* idx, const float* d2, size_t n) {
        const uint32_t leaf = lz.leaf_of[i];
        mc.covs[leaf] = regularized_covariance(lz.points, idx, n, lz.plane_eps);
        uint32_t* list = &mc.neighbors[leaf * mc.list_k];
        for (size_t m = 0; m < n; ++m) list[m] = lz.leaf_of[idx[m]];
        mc.reach[leaf] = n == mc.list_k && n > 0 ? std::sqrt(d2[n - 1]) : std::numeric_limits<float>::infinity();
        lz.state[leaf] = kReady;
      });
  lz.left -= wanted;
  if (lz.left == 0) {
    lz.grid.reset();
    lz.points = Cloud();
    lz.original_of = lz.leaf_of = lz.cell_pass = std::vector<uint32_t>();
    lz.state = std::vector<uint8_t>();
    c.complete.store(true, std::memory_order_release);
  }
}

void complete_covariances(const GicpCloud& c, int threads) {
  ensure_covariances(c, threads, [&](auto&& mark) {
    for (size_t i = 0; i < c.points.size(); ++i) mark(i);
  });
}

}  // namespace

GicpCloudPtr prepare_gicp_cloud(const Cloud& points, const GicpConfig& config) {
  GicpCloudPtr c = finite_points_and_tree(points);
  auto lz = std::make_unique<LazyCovariances>();
  to_leaf_order(*c, &lz->points, &lz->original_of);
  // Not initialised: each covariance is written when it is computed, before any read.
  c->covs.resize(c->points.size());
  if (c->points.empty()) {
    c->complete = true;
    return c;
  }
  lz->leaf_of.resize(lz->original_of.size());
  for (size_t leaf = 0; leaf < lz->original_of.size(); ++leaf) lz->leaf_of[lz->original_of[leaf]] = static_cast<uint32_t>(leaf);
  lz->grid = std::make_unique<KnnGrid>(lz->points, *c->tree, static_cast<size_t>(std::max(config.k_neighbors, 1)),
                                       lz->original_of.data());
  lz->state.assign(c->points.size(), kPending);
  lz->cell_pass.assign(lz->grid->cells(), 0);
  lz->left = c->points.size();
  lz->plane_eps = config.plane_eps;
  c->lazy = std::move(lz);
  // Not value-initialised: only the lists of points a fit pairs are ever written (or read).
  c->list_k = static_cast<size_t>(std::max(config.k_neighbors, 1));
  c->neighbors.reset(new uint32_t[c->points.size() * c->list_k]);
  c->reach.assign(c->points.size(), 0.0f);
  return c;
}

GicpCloudPtr prepare_gicp_cloud_from_moments(const Cloud& points, double voxel_m, const GicpConfig& config) {
  GicpCloudPtr c = finite_points_and_tree(points);
  c->covs = estimate_covariances_from_moments(c->points, voxel_m, config.k_neighbors, config.plane_eps);
  to_leaf_order(*c);
  c->complete = true;
  return c;
}

size_t gicp_cloud_size(const GicpCloud& cloud) { return cloud.points.size(); }
const Cloud& gicp_cloud_points(const GicpCloud& cloud) { return cloud.points; }
const std::vector<Eigen::Matrix3f>& gicp_cloud_covariances(const GicpCloud& cloud) {
  complete_covariances(cloud, 0);
  return cloud.covs;
}
bool gicp_cloud_covariances_complete(const GicpCloud& cloud) { return cloud.complete.load(std::memory_order_acquire); }

namespace {

// The per-point state of a fit (about 100 bytes a source point), kept by each thread from
// one fit to the next: a merge runs dozens of fits on the same threads, and memory freed
// between them goes back to the system, so fresh buffers would be paid as page faults (an
// eighth of a KITTI fit's time on one thread) rather than as computation. Every entry a fit
// reads is reset or written by that fit first, so a fit's result does not depend on the one
// before. Held until the thread ends, at the size of its largest source.
struct FitState {
  std::vector<int64_t> correspondence;  // target index of source point i, -1 = none
  // Where point i was when its correspondence was last searched, and the squared distance it
  // may move from there with that correspondence staying its nearest target point (0: none).
  std::vector<Eigen::Vector3f> searched_at;
  std::vector<float> keep_sq;
  // M'_i = (R^T C_j R + C_i)^-1 of point i at the last linearisation (in the source frame,
  // rotation R_linearized; see add_factor()). The Levenberg-Marquardt
  // trials of that iteration reuse it: it is the inverse of a 3x3 a point a trial otherwise,
  // most of a trial's cost, and the trial only has to tell whether the step lowers the cost
  // of the problem that was linearised (correspondences and weights fixed).
  std::vector<Eigen::Matrix3d> mahalanobis;

  // Ready for a source of n points: no correspondences, nothing kept. searched_at and
  // mahalanobis are only read where a correspondence of this fit wrote them.
  void reset(size_t n) {
    correspondence.assign(n, -1);
    keep_sq.assign(n, 0.0f);
    searched_at.resize(n);
    mahalanobis.resize(n);
  }
};

FitState& thread_fit_state() {
  thread_local FitState state;
  return state;
}

// State of one registration, allocated once and reused by every iteration.
struct Problem {
  const GicpCloud& target;
  const GicpCloud& source;
  float max_sq_dist;
  std::vector<int64_t>& correspondence;  // FitState's
  std::vector<Eigen::Vector3f>& searched_at;
  std::vector<float>& keep_sq;
  bool reuse = true;  // GicpConfig::reuse_correspondences
  bool list_search = true;  // GicpConfig::neighbor_list_search
  std::vector<Eigen::Matrix3d>& mahalanobis;
  ReductionWorkspace ws;
  Eigen::Matrix3d R_linearized = Eigen::Matrix3d::Identity();  // T.linear() at the last linearisation
};

// The GICP factor of source point i with target point j at transform T:
// r = q_j - T p_i, M = (C_j + R C_i R^T)^-1, cost r^T M r, J = dr/dxi for T * exp(xi).
// Evaluated in the source frame: with J = R [[p]x, -I], J^T M J = K^T M' K and
// J^T M r = K^T M' r', where K = [[p]x, -I], M' = R^T M R = (R^T C_j R + C_i)^-1 and
// r' = R^T r. K is a cross product and an identity, so the 6 x 6 blocks are a few 3 x 3
// products instead of two dense 3 x 6 ones. M' is stored for i (cost_at() rotates its
// residuals into the same frame).
inline void add_factor(Problem& pb, const Eigen::Isometry3d& T, const Eigen::Matrix3d& Rt, size_t i, int64_t j,
                       LinearSystem& sys) {
  const Eigen::Vector3d p = pb.source.points[i].cast<double>();
  const Eigen::Vector3d q = pb.target.points[j].cast<double>();
  const Eigen::Vector3d r = Rt * (q - T.translation()) - p;  // R^T (q - R p - t)
  // R^T C_j R + C_i is symmetric (both covariances are): its upper triangle only, from
  // A = R^T C_j, and its inverse from the six distinct cofactors (69 multiplications where
  // the dense expressions take 84; a factor is built for every inlier of every linearisation).
  const Eigen::Matrix3f& Cj = pb.target.covs[j];
  const Eigen::Matrix3f& Ci = pb.source.covs[i];
  double A[3][3];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) A[r][c] = Rt(r, 0) * Cj(0, c) + Rt(r, 1) * Cj(1, c) + Rt(r, 2) * Cj(2, c);
  auto entry = [&](int r, int c) { return A[r][0] * Rt(c, 0) + A[r][1] * Rt(c, 1) + A[r][2] * Rt(c, 2) + Ci(r, c); };
  const double c00 = entry(0, 0), c01 = entry(0, 1), c02 = entry(0, 2), c11 = entry(1, 1), c12 = entry(1, 2),
               c22 = entry(2, 2);
  const double m00 = c11 * c22 - c12 * c12, m01 = c02 * c12 - c01 * c22, m02 = c01 * c12 - c02 * c11;
  const double m11 = c00 * c22 - c02 * c02, m12 = c01 * c02 - c00 * c12, m22 = c00 * c11 - c01 * c01;
  const double inv_det = 1.0 / (c00 * m00 + c01 * m01 + c02 * m02);
  Eigen::Matrix3d M;
  M << m00, m01, m02, m01, m11, m12, m02, m12, m22;
  M *= inv_det;
  pb.mahalanobis[i] = M;
  const Eigen::Vector3d Mr = M * r;
  sys.error += r.dot(Mr);
  sys.sq_dist += r.squaredNorm();
  ++sys.inliers;
  // The products with [p]x = [[0, -z, y], [z, 0, -x], [-y, x, 0]] written out without its
  // zero diagonal: a zero term adds nothing to a sum (t + 0 = t), so each entry is the dense
  // product's, bit for bit, from two multiplications instead of three.
  const double x = p.x(), y = p.y(), z = p.z();
  Eigen::Matrix3d PM;  // [p]x M' = -[p]x^T M'
  for (int j = 0; j < 3; ++j) {
    PM(0, j) = -z * M(1, j) + y * M(2, j);
    PM(1, j) = z * M(0, j) + -x * M(2, j);
    PM(2, j) = -y * M(0, j) + x * M(1, j);
  }
  for (int i = 0; i < 3; ++i) {  // [p]x^T M' [p]x = -PM [p]x
    sys.H(i, 0) -= PM(i, 1) * z + PM(i, 2) * -y;
    sys.H(i, 1) -= PM(i, 0) * -z + PM(i, 2) * x;
    sys.H(i, 2) -= PM(i, 0) * y + PM(i, 1) * -x;
  }
  sys.H.topRightCorner<3, 3>() += PM;  // [p]x^T M' (-I)
  sys.H.bottomRightCorner<3, 3>() += M;
  sys.b(0) -= -z * Mr(1) + y * Mr(2);  // [p]x^T M' r' = -[p]x Mr
  sys.b(1) -= z * Mr(0) + -x * Mr(2);
  sys.b(2) -= -y * Mr(0) + x * Mr(1);
  sys.b.tail<3>() -= Mr;
}

// A bound a little above the squared distance to the last correspondence: the nearest
// point is no farther, and the strict comparison of NearestWithin still admits that one.
constexpr float kBoundSlack = 1.0f + 1e-4f;

// The search ball of a point is widened by this much beyond its last correspondence's
// distance, so that the second closest target point is found too: the gap between the two
// lets the following iterations keep the correspondence without a search while the point
// moves less than half of it. Late iterations move points by millimetres to a few
// centimetres; a wider ball prunes less.
constexpr float kReuseWideningM = 0.05f;
// Float distances at map coordinates (hundreds of metres) are exact to about 1e-4 m: the
// gap is shrunk by this much so that rounding cannot make another point the nearest.
constexpr float kReuseMarginM = 1e-3f;

// Float distances of points at map coordinates are good to about 1e-4 m: a search ball must
// lie this much inside a neighbour list's ball for the list to hold every point of it.
constexpr float kListMarginM = 1e-3f;

enum class ListSearch { kAnswered, kTie };

// The nearest and second nearest target points to q closer than sqrt(bound), among the k
// nearest neighbours of target point `last`, when the search ball around q lies inside their
// ball (|q - last| + sqrt(bound) + margin <= reach[last]): every target point within the
// search ball is then in the list (triangle inequality), so this is what the k-d tree finds,
// with the tree's float distance (x, y, z summed in that order) and its result-set rule.
// kTie when two listed points are exactly as near: which one the tree keeps depends on its
// visiting order, so the caller asks the tree.
ListSearch nearest_two_in_list(const GicpCloud& target, int64_t last, const Eigen::Vector3f& q, float bound,
                               int64_t* nearest, float* sq_dist, float* second_sq_dist) {
  NearestTwoWithin result(bound);
  bool tie = false;
  const uint32_t* list = &target.neighbors[static_cast<size_t>(last) * target.list_k];
  for (size_t m = 0; m < target.list_k; ++m) {
    const Eigen::Vector3f& p = target.points[list[m]];
    const float dx = q.x() - p.x(), dy = q.y() - p.y(), dz = q.z() - p.z();
    const float d = dx * dx + dy * dy + dz * dz;
    if (!(d < result.worstDist())) continue;
    if (result.found && d == result.sq_dist) tie = true;
    if (d < result.sq_dist) tie = false;
    result.addPoint(d, list[m]);
  }
  if (tie) return ListSearch::kTie;
  *second_sq_dist = result.second_sq_dist;
  *nearest = result.found ? static_cast<int64_t>(result.index) : -1;
  if (result.found) *sq_dist = result.sq_dist;
  return ListSearch::kAnswered;
}

// Finds every source point's correspondence at T and builds the normal equations.
// The search radius of a point starts at its last correspondence's distance at T (when
// that is within the outlier distance), widened by kReuseWideningM: the nearest point is no
// farther, so the result is the same as a search over the whole radius, and after the first
// iterations (steps of centimetres) the ball is a few centimetres wide instead of
// max_correspondence_m, which prunes most of the k-d tree's branches. A point that moved
// less than half the gap between its nearest and second nearest target point since its
// last search keeps its correspondence (no other point can have become nearer): the same
// correspondences as a search, without it.
// With both clouds' covariances computed, one pass searches and adds each factor. Otherwise
// a first pass searches, the covariances of the points it paired are computed, and a second
// pass adds the factors: the same factors in the same chunks, so the same sums.
LinearSystem linearize(Problem& pb, const Eigen::Isometry3d& T) {
  const Eigen::Matrix3f Rf = T.linear().cast<float>();
  const Eigen::Vector3f tf = T.translation().cast<float>();
  const Eigen::Matrix3d Rt = T.linear().transpose();
  pb.R_linearized = T.linear();
  const bool fused = pb.target.complete.load(std::memory_order_acquire) && pb.source.complete.load(std::memory_order_acquire);
  // The correspondence of source point i at T, and its factor when `fused`.
  auto search = [&](size_t i, LinearSystem& sys) {
    const Eigen::Vector3f q = Rf * pb.source.points[i] + tf;
    const int64_t last = pb.correspondence[i];
    if (pb.reuse && last >= 0 && (q - pb.searched_at[i]).squaredNorm() < pb.keep_sq[i]) {
      // Still the nearest; within the outlier distance or not, as a search would find it.
      if ((pb.target.points[last] - q).squaredNorm() < pb.max_sq_dist) {
        if (fused) add_factor(pb, T, Rt, i, last, sys);
      } else {
        pb.correspondence[i] = -1;
      }
      return;
    }
    float bound = pb.max_sq_dist;
    float last_sq = 0.0f;
    if (last >= 0) {
      last_sq = (pb.target.points[last] - q).squaredNorm();
      const float d = std::sqrt(kBoundSlack * last_sq + 1e-12f) + (pb.reuse ? kReuseWideningM : 0.0f);
      bound = std::min(bound, d * d);
    }
    float d2 = 0.0f, second = 0.0f;
    int64_t j = -1;
    // The last correspondence's neighbour list holds the ball when its own reach exceeds the
    // distance to q plus the ball's radius (reach 0 where no list was kept).
    if (pb.list_search && last >= 0 && !pb.target.reach.empty() &&
        std::sqrt(last_sq) + std::sqrt(bound) + kListMarginM <= pb.target.reach[static_cast<size_t>(last)] &&
        nearest_two_in_list(pb.target, last, q, bound, &j, &d2, &second) == ListSearch::kAnswered) {
      ++sys.list_searches;
    } else {
      j = nearest_two_within(*pb.target.tree, q, bound, &d2, &second);
    }
    ++sys.searches;
    pb.correspondence[i] = j;
    pb.searched_at[i] = q;
    const float keep = j >= 0 ? 0.5f * (std::sqrt(second) - std::sqrt(d2) - kReuseMarginM) : 0.0f;
    pb.keep_sq[i] = keep > 0.0f ? keep * keep : 0.0f;
    if (fused && j >= 0) add_factor(pb, T, Rt, i, j, sys);
  };
  LinearSystem total = reduce_omp(pb.source.points.size(), pb.ws, search);
  if (!fused) {
    const size_t searches = total.searches, list_searches = total.list_searches;
    ensure_covariances(pb.source, pb.ws.threads, [&](auto&& mark) {
      for (size_t i = 0; i < pb.correspondence.size(); ++i)
        if (pb.correspondence[i] >= 0) mark(i);
    });
    ensure_covariances(pb.target, pb.ws.threads, [&](auto&& mark) {
      for (const int64_t j : pb.correspondence)
        if (j >= 0) mark(static_cast<size_t>(j));
    });
    total = reduce_omp(pb.source.points.size(), pb.ws, [&](size_t i, LinearSystem& sys) {
      const int64_t j = pb.correspondence[i];
      if (j >= 0) add_factor(pb, T, Rt, i, j, sys);
    });
    total.searches = searches;
    total.list_searches = list_searches;
  }
  // add_factor() fills H's upper blocks only; the lower-left one is their transpose.
  total.H.bottomLeftCorner<3, 3>() = total.H.topRightCorner<3, 3>().transpose();
  return total;
}

// The cost at T with the correspondences and weights of the last linearisation, whose
// M' are in the source frame at that linearisation's rotation R0: r' = R0^T (q - T p).
double cost_at(Problem& pb, const Eigen::Isometry3d& T) {
  const Eigen::Matrix3d R0t = pb.R_linearized.transpose();
  const Eigen::Matrix3d A = R0t * T.linear();
  const Eigen::Vector3d a = R0t * T.translation();
  return reduce_omp(pb.source.points.size(), pb.ws, [&](size_t i, LinearSystem& sys) {
           const int64_t j = pb.correspondence[i];
           if (j < 0) return;
           const Eigen::Vector3d r =
               R0t * pb.target.points[j].cast<double>() - (A * pb.source.points[i].cast<double>() + a);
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

// Up to this many threads the two clouds of prepare_gicp_pair() are prepared side by
// side, one thread each; with more, one after the other, each on all of them (OpenMP runs a
// parallel region nested in another on one thread, so side by side would use only two).
constexpr int kMaxThreadsForSideBySidePreparation = 3;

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
  FitState& state = thread_fit_state();
  state.reset(source.points.size());
  Problem pb{target, source, max_d * max_d, state.correspondence, state.searched_at, state.keep_sq,
             config.reuse_correspondences, config.neighbor_list_search, state.mahalanobis,
             ReductionWorkspace(config.threads)};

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
    out.searches += sys.searches;
    out.list_searches += sys.list_searches;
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
  if (last_at_T || out.converged) {
    fill_statistics(last, source.points.size(), out);
  } else {
    const LinearSystem final_sys = linearize(pb, T);
    out.searches += final_sys.searches;
    out.list_searches += final_sys.list_searches;
    fill_statistics(final_sys, source.points.size(), out);
  }
  out.T_target_source = T;
  return out;
}

GicpCloudPair prepare_gicp_pair(const Cloud& target, const Cloud& source, const GicpConfig& config) {
  GicpCloudPair p;
  const int threads = threads_or_default(config.threads);
  if (threads >= 2 && threads <= kMaxThreadsForSideBySidePreparation) {
    // Each cloud on a thread of its own: preparing one is a serial tree build and grid setup
    // around a parallel covariance loop, so two side by side keep both threads busy where
    // one after the other would leave one idle through the serial parts. Nothing may leave
    // an OpenMP region: a failure (bad_alloc) is carried out of it and rethrown.
    GicpConfig one = config;
    one.threads = 1;
    std::exception_ptr failed[2];
#pragma omp parallel sections num_threads(2)
    {
#pragma omp section
      try { p.target = prepare_gicp_cloud(target, one); } catch (...) { failed[0] = std::current_exception(); }
#pragma omp section
      try { p.source = prepare_gicp_cloud(source, one); } catch (...) { failed[1] = std::current_exception(); }
    }
    for (const auto& e : failed)
      if (e) std::rethrow_exception(e);
  } else {
    p.target = prepare_gicp_cloud(target, config);
    p.source = prepare_gicp_cloud(source, config);
  }
  return p;
}

GicpResult align_gicp(const Cloud& target, const Cloud& source, const Pose& T_init,
                      const GicpConfig& config) {
  const GicpCloudPair p = prepare_gicp_pair(target, source, config);
  return align_gicp(*p.target, *p.source, T_init, config);
}

}  // namespace frame
