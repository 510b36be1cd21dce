#include "core/index/place_index.hpp"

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

using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, QMatrix>, QMatrix, -1, size_t>;

}  // namespace

struct PlaceIndex::Impl {
  QMatrix q;
  std::unique_ptr<Tree> tree;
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
  impl_->tree->findNeighbors(result, q.data(), nanoflann::SearchParams());
  std::vector<Neighbor> out;
  out.reserve(result.size());
  for (size_t i = 0; i < result.size(); ++i)
    out.push_back({static_cast<int>(idx[i]), std::sqrt(d2[i])});
  return out;
}

}  // namespace frame
