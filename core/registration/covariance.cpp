#include "core/registration/covariance.hpp"

#include "core/registration/grid_knn.hpp"

#include <Eigen/Eigenvalues>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <array>
#include <cmath>

namespace frame {

namespace {

// Neighbours a covariance gathers on the stack (k = 20 in the merge and the bench); more are
// summed from the cloud directly.
constexpr size_t kMaxGatheredNeighbors = 64;

// Sums over neighbours in two lanes, the even-numbered ones and the odd-numbered ones, added
// at the end: one SSE2 instruction does both lanes' double arithmetic, half the
// instructions of one running sum. Without SSE2 the same two sums, so the same result.
struct TwoLanes {
#if defined(__SSE2__)
  __m128d v = _mm_setzero_pd();
  static __m128d load(const double* p) { return _mm_loadu_pd(p); }
  void add(__m128d x) { v = _mm_add_pd(v, x); }
  double total() const {
    alignas(16) double l[2];
    _mm_store_pd(l, v);
    return l[0] + l[1];
  }
#else
  double v[2] = {0.0, 0.0};
  double total() const { return v[0] + v[1]; }
#endif
};

}  // namespace

Eigen::Matrix3f regularized_covariance(const Cloud& points, const uint32_t* neighbors, size_t n,
                                       double plane_eps) {
  if (n < kMinCovarianceNeighbors) return Eigen::Matrix3f::Identity();
  // Centred two-pass sums in double: the one-pass form loses the small (normal) eigenvalue
  // to cancellation at map coordinates of hundreds of metres.
  double mean[3], c[6];  // c: 00, 01, 02, 11, 12, 22
  if (n > kMaxGatheredNeighbors) {
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    for (size_t i = 0; i < n; ++i) m += points[neighbors[i]].cast<double>();
    m /= static_cast<double>(n);
    std::fill(c, c + 6, 0.0);
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d d = points[neighbors[i]].cast<double>() - m;
      c[0] += d(0) * d(0), c[1] += d(1) * d(0), c[2] += d(2) * d(0);
      c[3] += d(1) * d(1), c[4] += d(2) * d(1), c[5] += d(2) * d(2);
    }
  } else {
    // The neighbours are scattered over the cloud: gathered once, in double, axis by axis,
    // padded to an even count for the two lanes (0 in the sum of the mean, the mean in the
    // centred sums: either adds exactly 0).
    alignas(16) double xyz[3][kMaxGatheredNeighbors];
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3f& p = points[neighbors[i]];
      xyz[0][i] = p.x(), xyz[1][i] = p.y(), xyz[2][i] = p.z();
    }
    const size_t even = n + (n & 1);
    if (n & 1) xyz[0][n] = xyz[1][n] = xyz[2][n] = 0.0;
    for (int a = 0; a < 3; ++a) {
      TwoLanes sum;
#if defined(__SSE2__)
      for (size_t i = 0; i < even; i += 2) sum.add(TwoLanes::load(&xyz[a][i]));
#else
      for (size_t i = 0; i < even; i += 2) sum.v[0] += xyz[a][i], sum.v[1] += xyz[a][i + 1];
#endif
      mean[a] = sum.total() / static_cast<double>(n);
    }
    if (n & 1) xyz[0][n] = mean[0], xyz[1][n] = mean[1], xyz[2][n] = mean[2];
    // The six distinct entries only: d_i d_j = d_j d_i exactly, so the mirrored entries are
    // those of the full outer products, bit for bit.
    TwoLanes s[6];
#if defined(__SSE2__)
    const __m128d mx = _mm_set1_pd(mean[0]), my = _mm_set1_pd(mean[1]), mz = _mm_set1_pd(mean[2]);
    for (size_t i = 0; i < even; i += 2) {
      const __m128d d0 = _mm_sub_pd(TwoLanes::load(&xyz[0][i]), mx);
      const __m128d d1 = _mm_sub_pd(TwoLanes::load(&xyz[1][i]), my);
      const __m128d d2 = _mm_sub_pd(TwoLanes::load(&xyz[2][i]), mz);
      s[0].add(_mm_mul_pd(d0, d0)), s[1].add(_mm_mul_pd(d1, d0)), s[2].add(_mm_mul_pd(d2, d0));
      s[3].add(_mm_mul_pd(d1, d1)), s[4].add(_mm_mul_pd(d2, d1)), s[5].add(_mm_mul_pd(d2, d2));
    }
#else
    for (size_t i = 0; i < even; ++i) {
      const int l = static_cast<int>(i & 1);
      const double d0 = xyz[0][i] - mean[0], d1 = xyz[1][i] - mean[1], d2 = xyz[2][i] - mean[2];
      s[0].v[l] += d0 * d0, s[1].v[l] += d1 * d0, s[2].v[l] += d2 * d0;
      s[3].v[l] += d1 * d1, s[4].v[l] += d2 * d1, s[5].v[l] += d2 * d2;
    }
#endif
    for (int e = 0; e < 6; ++e) c[e] = s[e].total();
  }
  // Divided before mirroring: the same entries as dividing the full matrix, six divisions
  // instead of nine.
  for (double& e : c) e /= static_cast<double>(n);
  Eigen::Matrix3d C;
  C << c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5];
  return regularize(C, plane_eps);
}

Eigen::Vector3d smallest_eigenvector(const Eigen::Matrix3d& C_in) {
  // Written out on the six distinct entries of the symmetric matrix (its upper triangle)
  // rather than with Eigen's 3 x 3 expressions: the same formulas with six divisions
  // instead of nine and none of the mirrored products; it runs once a point of every cloud.
  // Scaled to a largest coefficient of 1, as Eigen's direct solver does: the determinant and
  // the cross products below neither underflow on millimetre neighbourhoods nor overflow.
  const double u00 = C_in(0, 0), u01 = C_in(0, 1), u02 = C_in(0, 2), u11 = C_in(1, 1), u12 = C_in(1, 2),
               u22 = C_in(2, 2);
  const double scale = std::max({std::abs(u00), std::abs(u01), std::abs(u02), std::abs(u11), std::abs(u12), std::abs(u22)});
  if (!(scale > 0.0) || !std::isfinite(scale)) return Eigen::Vector3d::UnitX();
  const double a00 = u00 / scale, a01 = u01 / scale, a02 = u02 / scale, a11 = u11 / scale, a12 = u12 / scale,
               a22 = u22 / scale;
  // Eigenvalues of a symmetric 3 x 3 matrix in closed form (the trigonometric solution of
  // its characteristic cubic): q + 2 p cos(phi + 2 pi k / 3), the smallest at k = 1.
  const double q = (a00 + a11 + a22) / 3.0;
  const double d00 = a00 - q, d11 = a11 - q, d22 = a22 - q;
  const double p2 = (d00 * d00 + d11 * d11 + d22 * d22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) / 6.0;
  if (!(p2 > kIsotropicP2)) return Eigen::Vector3d::UnitX();  // isotropic: no direction is smallest
  const double p = std::sqrt(p2);
  const double det = d00 * (d11 * d22 - a12 * a12) - a01 * (a01 * d22 - a12 * a02) + a02 * (a01 * a12 - d11 * a02);
  const double r = std::clamp(det / (2.0 * p2 * p), -1.0, 1.0);
  const double lambda = q + 2.0 * p * std::cos(std::acos(r) / 3.0 + 2.0 * M_PI / 3.0);
  // The eigenvector is orthogonal to every row of C - lambda I: the largest cross product of
  // two rows is the best conditioned. Rows that are parallel to within rounding (the two
  // smallest eigenvalues equal to within kParallelRowsSin of the spread: a line) have a cross
  // product of rounding noise, in any direction; then every vector orthogonal to the rows
  // is in the eigenspace.
  const Eigen::Vector3d r0(a00 - lambda, a01, a02), r1(a01, a11 - lambda, a12), r2(a02, a12, a22 - lambda);
  const Eigen::Vector3d c[3] = {r0.cross(r1), r0.cross(r2), r1.cross(r2)};
  const double n2[3] = {c[0].squaredNorm(), c[1].squaredNorm(), c[2].squaredNorm()};
  const int best = n2[0] >= n2[1] ? (n2[0] >= n2[2] ? 0 : 2) : (n2[1] >= n2[2] ? 1 : 2);
  const double rn[3] = {r0.squaredNorm(), r1.squaredNorm(), r2.squaredNorm()};
  const int longest = rn[0] >= rn[1] ? (rn[0] >= rn[2] ? 0 : 2) : (rn[1] >= rn[2] ? 1 : 2);
  if (n2[best] > kParallelRowsSin * kParallelRowsSin * rn[longest] * rn[longest]) return c[best] / std::sqrt(n2[best]);
  // The rows are parallel to one direction u (A = a u u^T): any vector orthogonal to u.
  const Eigen::Vector3d u = longest == 0 ? r0 : (longest == 1 ? r1 : r2);
  if (!(rn[longest] > 0.0)) return Eigen::Vector3d::UnitX();
  return u.unitOrthogonal();
}

Eigen::Matrix3f regularize(const Eigen::Matrix3d& C, double plane_eps) {
  // U diag(eps, 1, 1) U^T = I - (1 - eps) n n^T with n the smallest eigenvector: the other
  // two eigenvectors are not needed.
  const Eigen::Vector3d n = smallest_eigenvector(C);
  return (Eigen::Matrix3d::Identity() - (1.0 - plane_eps) * n * n.transpose()).cast<float>();
}

Eigen::Matrix3f regularize_by_eigendecomposition(const Eigen::Matrix3d& C, double plane_eps) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  const Eigen::Vector3d values(plane_eps, 1.0, 1.0);  // ascending, like Eigen's eigenvalues
  const Eigen::Matrix3d& V = eig.eigenvectors();
  return (V * values.asDiagonal() * V.transpose()).cast<float>();
}

Covariances estimate_covariances(const Cloud& points, const KdTree& tree, int k, double plane_eps,
                                 int threads) {
  Covariances covs(points.size());
  for_each_knn(points, tree, static_cast<size_t>(std::max(k, 1)), threads,
               [&](size_t i, const uint32_t* idx, const float*, size_t n) {
                 covs[i] = regularized_covariance(points, idx, n, plane_eps);
               });
  return covs;
}

namespace {

// Cell coordinates packed in 64 bits, 21 bits an axis, z lowest: the three cells of a column
// (x, y, z - 1 .. z + 1) are consecutive keys. Coordinates are relative to the cloud's first
// point, so they stay far from the 21-bit wrap.
constexpr int64_t kCellBias = 1 << 20;
inline uint64_t cell_key(int64_t x, int64_t y, int64_t z) {
  return (static_cast<uint64_t>((x + kCellBias) & 0x1FFFFF) << 42) |
         (static_cast<uint64_t>((y + kCellBias) & 0x1FFFFF) << 21) | static_cast<uint64_t>((z + kCellBias) & 0x1FFFFF);
}

struct Moments {
  double n = 0.0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();  // sum of p p^T, p relative to the origin
  Moments& operator+=(const Moments& o) {
    n += o.n, sum += o.sum, outer += o.outer;
    return *this;
  }
};

}  // namespace

Covariances estimate_covariances_from_moments(const Cloud& points, double voxel_m, int k, double plane_eps) {
  Covariances covs(points.size(), Eigen::Matrix3f::Identity());
  if (points.empty() || !(voxel_m > 0.0)) return covs;
  const double inv = 1.0 / (voxel_m * moment_cell_voxels(k));
  // Relative to one point of the cloud: one-pass sums at map coordinates of hundreds of
  // metres would lose the normal's small eigenvalue to cancellation.
  const auto finite = std::find_if(points.begin(), points.end(), [](const Eigen::Vector3f& p) { return p.allFinite(); });
  if (finite == points.end()) return covs;
  const Eigen::Vector3d origin = finite->cast<double>();
  struct Binned { uint64_t key; uint32_t point; std::array<int64_t, 3> cell; };
  std::vector<Binned> bins;
  bins.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d p = (points[i].cast<double>() - origin) * inv;
    // Non-finite, or so far off that a neighbour cell would wrap: identity.
    if (!(p.cwiseAbs().maxCoeff() < static_cast<double>(kCellBias - 2))) continue;
    const std::array<int64_t, 3> c{static_cast<int64_t>(std::floor(p.x())), static_cast<int64_t>(std::floor(p.y())),
                                   static_cast<int64_t>(std::floor(p.z()))};
    bins.push_back({cell_key(c[0], c[1], c[2]), static_cast<uint32_t>(i), c});
  }
  std::sort(bins.begin(), bins.end(), [](const Binned& a, const Binned& b) { return a.key < b.key; });
  // Cells: runs of one key, with their moments.
  std::vector<uint64_t> keys;
  std::vector<size_t> first;  // index into bins of each cell's first point
  std::vector<Moments> moments;
  for (size_t b = 0; b < bins.size(); ++b) {
    if (b == 0 || bins[b].key != bins[b - 1].key) {
      keys.push_back(bins[b].key);
      first.push_back(b);
      moments.emplace_back();
    }
    const Eigen::Vector3d p = points[bins[b].point].cast<double>() - origin;
    Moments& m = moments.back();
    m.n += 1.0, m.sum += p, m.outer.noalias() += p * p.transpose();
  }
  first.push_back(bins.size());
  for (size_t c = 0; c < keys.size(); ++c) {
    const auto& at = bins[first[c]].cell;
    Moments block;
    for (int64_t dx = -1; dx <= 1; ++dx)
      for (int64_t dy = -1; dy <= 1; ++dy) {
        const uint64_t lo = cell_key(at[0] + dx, at[1] + dy, at[2] - 1), hi = cell_key(at[0] + dx, at[1] + dy, at[2] + 1);
        for (auto it = std::lower_bound(keys.begin(), keys.end(), lo); it != keys.end() && *it <= hi; ++it)
          block += moments[static_cast<size_t>(it - keys.begin())];
      }
    if (block.n < static_cast<double>(kMinCovarianceNeighbors)) continue;  // identity
    const Eigen::Vector3d mean = block.sum / block.n;
    const Eigen::Matrix3f C = regularize(block.outer / block.n - mean * mean.transpose(), plane_eps);
    for (size_t b = first[c]; b < first[c + 1]; ++b) covs[bins[b].point] = C;
  }
  return covs;
}

}  // namespace frame
