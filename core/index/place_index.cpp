#include "core/index/place_index.hpp"

#include <Eigen/Eigenvalues>
#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <queue>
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

// Squared distance of two rows of `dim` floats, abandoned once past `limit`.
inline float distance2(const float* a, const float* b, size_t dim, float limit) {
  float d2 = 0;
  for (size_t i = 0; i < dim; i += 8) {
    const size_t end = std::min(dim, i + 8);
    for (size_t j = i; j < end; ++j) d2 += (a[j] - b[j]) * (a[j] - b[j]);
    if (d2 > limit) return d2;
  }
  return d2;
}

// The k best (squared distance, row) seen so far: a max-heap on the distance.
class KBest {
 public:
  explicit KBest(size_t k) : k_(k) { heap_.reserve(k + 1); }
  bool full() const { return heap_.size() == k_; }
  float worst() const { return full() ? heap_.front().first : INFINITY; }
  void offer(float d2, uint32_t row) {
    if (full() && d2 >= heap_.front().first) return;
    heap_.emplace_back(d2, row);
    std::push_heap(heap_.begin(), heap_.end());
    if (heap_.size() > k_) {
      std::pop_heap(heap_.begin(), heap_.end());
      heap_.pop_back();
    }
  }
  std::vector<std::pair<float, uint32_t>> sorted() {
    std::sort_heap(heap_.begin(), heap_.end());
    return std::move(heap_);
  }

 private:
  size_t k_;
  std::vector<std::pair<float, uint32_t>> heap_;
};

// A k-d tree over the first `axes` coordinates of the rows, with each node's bounding box
// in those coordinates. Rows are stored in leaf order, so that a leaf is contiguous.
struct SubspaceTree {
  struct Node {
    uint32_t begin = 0, end = 0;      // rows
    int32_t left = -1, right = -1;    // children, -1 for a leaf
  };
  size_t axes = 0;
  std::vector<Node> nodes;
  std::vector<float> lo, hi;  // node x axes

  // Squared distance from r to node's box in the tree's axes: a lower bound on the squared
  // distance, in the whole of q, to any row under the node.
  float bound(const float* r, size_t node) const {
    const float* l = &lo[node * axes];
    const float* h = &hi[node * axes];
    float d2 = 0;
    for (size_t a = 0; a < axes; ++a) {
      const float d = std::max({l[a] - r[a], r[a] - h[a], 0.0f});
      d2 += d * d;
    }
    return d2;
  }

  // Builds over rows order[begin, end) of Q, permuting `order` into leaf order.
  int32_t build(const std::vector<float>& Q, size_t dim, uint32_t begin, uint32_t end,
                size_t leaf_size, std::vector<uint32_t>& order) {
    const auto id = static_cast<int32_t>(nodes.size());
    nodes.push_back({begin, end, -1, -1});
    lo.resize(nodes.size() * axes, INFINITY);
    hi.resize(nodes.size() * axes, -INFINITY);
    for (uint32_t i = begin; i < end; ++i)
      for (size_t a = 0; a < axes; ++a) {
        const float v = Q[order[i] * dim + a];
        lo[id * axes + a] = std::min(lo[id * axes + a], v);
        hi[id * axes + a] = std::max(hi[id * axes + a], v);
      }
    if (end - begin <= leaf_size) return id;
    size_t axis = 0;
    for (size_t a = 1; a < axes; ++a)
      if (hi[id * axes + a] - lo[id * axes + a] > hi[id * axes + axis] - lo[id * axes + axis]) axis = a;
    const uint32_t mid = begin + (end - begin) / 2;  // equal halves even when values repeat: depth is log(n)
    std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                     [&](uint32_t x, uint32_t y) { return Q[x * dim + axis] < Q[y * dim + axis]; });
    const int32_t left = build(Q, dim, begin, mid, leaf_size, order);
    const int32_t right = build(Q, dim, mid, end, leaf_size, order);
    nodes[id].left = left, nodes[id].right = right;
    return id;
  }
};

}  // namespace

// The q vectors are held in their principal axes (centred, rotated by the eigenvectors of
// their covariance, largest variance first). A rotation keeps every distance; what changes
// is that a k-d tree splits on the axes where the q differ. Raw q spread their variance over
// all 64 axes, so a tree could not prune and a query visited most of the index; in the
// principal axes the first three hold 82% of the variance on balm and the tree prunes.
struct PlaceIndex::Impl {
  IndexSearchPolicy policy;
  QMatrix q;                   // rotated; in leaf order when `sub` is built
  std::vector<uint32_t> ids;   // row -> index into `own`
  Eigen::VectorXf mean;
  Eigen::MatrixXf basis;       // columns: principal axes, largest variance first
  std::unique_ptr<Tree> tree;  // exact search (small maps)
  SubspaceTree sub;            // bounded search (large maps)

  void rotate(const float* in, float* out) const {
    const Eigen::Map<const Eigen::VectorXf> v(in, mean.size());
    Eigen::Map<Eigen::VectorXf>(out, mean.size()).noalias() = basis.transpose().lazyProduct(v - mean);
  }

  std::vector<std::pair<float, uint32_t>> bounded_search(const float* r, size_t k) const {
    const size_t dim = q.dim;
    KBest best(k);
    const size_t budget = std::max(policy.examined_budget, 8 * k);
    size_t examined = 0;
    using Item = std::pair<float, int32_t>;  // bound, node
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
    queue.emplace(sub.bound(r, 0), 0);
    while (!queue.empty() && examined < budget) {
      auto [bound, node] = queue.top();
      queue.pop();
      if (bound >= best.worst()) break;  // every node left is farther: the result is exact
      // Down to the nearer leaf, queueing the farther sides.
      while (sub.nodes[node].left >= 0) {
        const int32_t l = sub.nodes[node].left, rt = sub.nodes[node].right;
        const float bl = sub.bound(r, l), br = sub.bound(r, rt);
        const bool left_first = bl <= br;
        const float far_bound = left_first ? br : bl;
        if (far_bound < best.worst()) queue.emplace(far_bound, left_first ? rt : l);
        node = left_first ? l : rt;
        bound = left_first ? bl : br;
      }
      if (bound >= best.worst()) continue;
      const auto& leaf = sub.nodes[node];
      for (uint32_t row = leaf.begin; row < leaf.end; ++row)
        best.offer(distance2(r, &q.data[row * dim], dim, best.worst()), row);
      examined += leaf.end - leaf.begin;
    }
    return best.sorted();
  }
};

PlaceIndex::PlaceIndex(const std::vector<KeyframeDescriptor>& own, const IndexSearchPolicy& policy)
    : impl_(std::make_unique<Impl>()) {
  impl_->policy = policy;
  if (own.empty()) return;
  if (policy.tree_axes <= 0 || policy.leaf_size == 0) throw std::invalid_argument("PlaceIndex: tree_axes and leaf_size must be > 0");
  impl_->q.dim = own.front().d.q.size();
  if (impl_->q.dim == 0) throw std::invalid_argument("PlaceIndex: empty q vectors");
  if (own.size() > UINT32_MAX / impl_->q.dim) throw std::invalid_argument("PlaceIndex: too many keyframes");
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
  // The axes from an even sample of the rows: any orthonormal basis keeps distances, the
  // sample only has to find where the variance is, and the build stays linear in n.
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
  impl_->ids.resize(own.size());
  std::iota(impl_->ids.begin(), impl_->ids.end(), 0u);
  if (exact()) {
    impl_->tree = std::make_unique<Tree>(impl_->q.dim, impl_->q, nanoflann::KDTreeSingleIndexAdaptorParams(10));
    return;
  }
  SubspaceTree& sub = impl_->sub;
  sub.axes = std::min<size_t>(static_cast<size_t>(policy.tree_axes), impl_->q.dim);
  std::vector<uint32_t> order(own.size());
  std::iota(order.begin(), order.end(), 0u);
  sub.build(impl_->q.data, impl_->q.dim, 0, static_cast<uint32_t>(own.size()), policy.leaf_size, order);
  // Rows into leaf order: a leaf's rows are contiguous.
  std::vector<float> sorted(impl_->q.data.size());
  for (size_t i = 0; i < order.size(); ++i) {
    std::copy_n(&impl_->q.data[order[i] * impl_->q.dim], impl_->q.dim, &sorted[i * impl_->q.dim]);
    impl_->ids[i] = order[i];
  }
  impl_->q.data = std::move(sorted);
}

PlaceIndex::~PlaceIndex() = default;
PlaceIndex::PlaceIndex(PlaceIndex&&) noexcept = default;
PlaceIndex& PlaceIndex::operator=(PlaceIndex&&) noexcept = default;

size_t PlaceIndex::size() const { return impl_->q.kdtree_get_point_count(); }
int PlaceIndex::dim() const { return static_cast<int>(impl_->q.dim); }
bool PlaceIndex::exact() const { return size() <= impl_->policy.exact_up_to; }

size_t PlaceIndex::memory_bytes() const {
  size_t b = impl_->q.data.size() * sizeof(float) + impl_->ids.size() * sizeof(uint32_t) +
             static_cast<size_t>(impl_->basis.size() + impl_->mean.size()) * sizeof(float);
  if (impl_->tree) b += impl_->tree->usedMemory(*impl_->tree);
  b += impl_->sub.nodes.size() * sizeof(SubspaceTree::Node) + (impl_->sub.lo.size() + impl_->sub.hi.size()) * sizeof(float);
  return b;
}

namespace {
void check_query(const std::vector<float>& q, size_t dim) {
  if (q.size() != dim)
    throw std::invalid_argument("PlaceIndex: query q has " + std::to_string(q.size()) + " values, index has " +
                                std::to_string(dim));
}
}  // namespace

std::vector<Neighbor> PlaceIndex::knn(const std::vector<float>& q, int k) const {
  if (size() == 0 || k <= 0) return {};
  check_query(q, impl_->q.dim);
  const size_t n = std::min<size_t>(static_cast<size_t>(k), size());
  std::vector<float> rotated(q.size());
  impl_->rotate(q.data(), rotated.data());
  std::vector<Neighbor> out;
  out.reserve(n);
  if (impl_->tree) {
    std::vector<size_t> idx(n);
    std::vector<float> d2(n);
    nanoflann::KNNResultSet<float, size_t> result(n);
    result.init(idx.data(), d2.data());
    impl_->tree->findNeighbors(result, rotated.data(), nanoflann::SearchParams());
    for (size_t i = 0; i < result.size(); ++i) out.push_back({static_cast<int>(idx[i]), std::sqrt(d2[i])});
    return out;
  }
  for (const auto& [d2, row] : impl_->bounded_search(rotated.data(), n))
    out.push_back({static_cast<int>(impl_->ids[row]), std::sqrt(d2)});
  return out;
}

std::vector<Neighbor> PlaceIndex::knn_brute_force(const std::vector<float>& q, int k) const {
  if (size() == 0 || k <= 0) return {};
  check_query(q, impl_->q.dim);
  const size_t dim = impl_->q.dim;
  std::vector<float> rotated(q.size());
  impl_->rotate(q.data(), rotated.data());
  KBest best(std::min<size_t>(static_cast<size_t>(k), size()));
  for (uint32_t row = 0; row < size(); ++row)
    best.offer(distance2(rotated.data(), &impl_->q.data[row * dim], dim, INFINITY), row);
  std::vector<Neighbor> out;
  for (const auto& [d2, row] : best.sorted()) out.push_back({static_cast<int>(impl_->ids[row]), std::sqrt(d2)});
  return out;
}

}  // namespace frame
