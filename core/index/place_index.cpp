#include "core/index/place_index.hpp"

#include <Eigen/Eigenvalues>
#include <nanoflann.hpp>

#include <algorithm>
#include <stdexcept>

namespace frame {

namespace {

// nanoflann's dataset adaptor over a flat row-major copy of the q vectors.
struct QMatrix {
  std::vector<float> data;
  size_t dim = 0;
  size_t kdtree_get_point_count() const { return dim ? data.size() / dim : 0; }
  float kdtree_get_pt(size_t i, size_t d) const { return data[i * dim + d]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};

constexpr Eigen::Index kPcaSample = 2048;  // rows the principal axes are estimated from

using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, QMatrix>, QMatrix, -1, size_t>;

}  // namespace

// The tree holds the q vectors in their principal axes (centred, rotated by the eigenvectors
// of their covariance, largest variance first). A rotation keeps every distance, so the
// search stays exact; what changes is that a k-d tree splits on the axes where the q
// differ. Raw q spread their variance over all 64 axes (on balm 4 axes hold half of the
// per-axis variance), so the tree could not prune and a query visited most of the index
// (linear in the map: 9 ms at 100k keyframes, bench/bench_scale); in the principal axes
// the first three hold 82% of the variance on balm and the tree prunes.
struct PlaceIndex::Impl {
  QMatrix q;
  Eigen::VectorXf mean;
  Eigen::MatrixXf basis;  // columns: principal axes, largest variance first
  std::unique_ptr<Tree> tree;

  void rotate(const float* in, float* out) const {
    const Eigen::Map<const Eigen::VectorXf> v(in, mean.size());
    Eigen::Map<Eigen::VectorXf>(out, mean.size()).noalias() = basis.transpose().lazyProduct(v - mean);
  }
};

PlaceIndex::PlaceIndex(const std::vector<KeyframeDescriptor>& own) : impl_(std::make_unique<Impl>()) {
  if (own.empty()) return;
  impl_->q.dim = own.front().d.q.size();
  if (impl_->q.dim == 0) throw std::invalid_argument("PlaceIndex: empty q vectors");
  impl_->q.data.reserve(own.size() * impl_->q.dim);
  for (const auto& kf : own) {
    if (kf.d.q.size() != impl_->q.dim)
      throw std::invalid_argument("PlaceIndex: q vectors of different sizes (" + std::to_string(kf.d.q.size()) +
                                  " vs " + std::to_string(impl_->q.dim) + ")");
    impl_->q.data.insert(impl_->q.data.end(), kf.d.q.begin(), kf.d.q.end());
  }
  const Eigen::Index d = static_cast<Eigen::Index>(impl_->q.dim), n = static_cast<Eigen::Index>(own.size());
  Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> Q(impl_->q.data.data(), n, d);
  impl_->mean = Q.colwise().mean().transpose();
  // The axes from an even sample of the rows: any orthonormal basis keeps the search exact,
  // the sample only has to find where the variance is, and the build stays linear in n.
  const Eigen::Index rows = std::min<Eigen::Index>(n, kPcaSample);
  Eigen::MatrixXd centred(rows, d);
  for (Eigen::Index r = 0; r < rows; ++r)
    centred.row(r) = (Q.row(r * n / rows) - impl_->mean.transpose()).cast<double>();
  // lazyProduct: Eigen's blocked product would start its OpenMP threads for these small
  // matrices, which on a loaded machine costs more than the product.
  const Eigen::MatrixXd C = centred.transpose().lazyProduct(centred);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(C);
  impl_->basis = eig.eigenvectors().rowwise().reverse().cast<float>();  // ascending -> descending
  Eigen::VectorXf row(d);
  for (Eigen::Index r = 0; r < n; ++r) {
    impl_->rotate(&Q(r, 0), row.data());
    Q.row(r) = row.transpose();
  }
  impl_->tree = std::make_unique<Tree>(impl_->q.dim, impl_->q, nanoflann::KDTreeSingleIndexAdaptorParams(10));
}

PlaceIndex::~PlaceIndex() = default;
PlaceIndex::PlaceIndex(PlaceIndex&&) noexcept = default;
PlaceIndex& PlaceIndex::operator=(PlaceIndex&&) noexcept = default;

size_t PlaceIndex::size() const { return impl_->q.kdtree_get_point_count(); }
int PlaceIndex::dim() const { return static_cast<int>(impl_->q.dim); }

std::vector<Neighbor> PlaceIndex::knn(const std::vector<float>& q, int k) const {
  if (!impl_->tree || k <= 0) return {};
  if (q.size() != impl_->q.dim)
    throw std::invalid_argument("PlaceIndex: query q has " + std::to_string(q.size()) + " values, index has " +
                                std::to_string(impl_->q.dim));
  const size_t n = std::min<size_t>(static_cast<size_t>(k), size());
  std::vector<size_t> idx(n);
  std::vector<float> d2(n);
  nanoflann::KNNResultSet<float, size_t> result(n);
  result.init(idx.data(), d2.data());
  std::vector<float> rotated(q.size());
  impl_->rotate(q.data(), rotated.data());
  impl_->tree->findNeighbors(result, rotated.data(), nanoflann::SearchParams());
  std::vector<Neighbor> out;
  out.reserve(result.size());
  for (size_t i = 0; i < result.size(); ++i)
    out.push_back({static_cast<int>(idx[i]), std::sqrt(d2[i])});
  return out;
}

}  // namespace frame
