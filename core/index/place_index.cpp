#include "core/index/place_index.hpp"
#include "core/index/row_codes.hpp"

#include <Eigen/Eigenvalues>
#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>
#include <stdexcept>

namespace frame {

using index_detail::distance2;
using index_detail::RowCodes;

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

// The k best (squared distance, row) seen so far: a max-heap on the distance.
class KBest {
 public:
  explicit KBest(size_t k) : k_(k) { heap_.reserve(k + 1); }
  bool full() const { return heap_.size() == k_; }
  float worst() const { return full() ? heap_.front().first : INFINITY; }
  bool offer(float d2, uint32_t row) {
    if (full() && d2 >= heap_.front().first) return false;
    heap_.emplace_back(d2, row);
    std::push_heap(heap_.begin(), heap_.end());
    if (heap_.size() > k_) {
      std::pop_heap(heap_.begin(), heap_.end());
      heap_.pop_back();
    }
    return true;
  }
  std::vector<std::pair<float, uint32_t>> sorted() {
    std::sort_heap(heap_.begin(), heap_.end());
    return std::move(heap_);
  }

 private:
  size_t k_;
  std::vector<std::pair<float, uint32_t>> heap_;
};

inline void prefetch(const void* p, size_t bytes) {
#if defined(__SSE2__)
  constexpr size_t kLine = 64;
  const auto* c = static_cast<const char*>(p);
  for (size_t b = 0; b < bytes; b += kLine) _mm_prefetch(c + b, _MM_HINT_T0);
#else
  (void)p, (void)bytes;
#endif
}

// A k-d tree over the first `axes` coordinates of the rows, with each node's bounding box
// in those coordinates (as codes, rounded outwards: a box still holds its rows). Every
// split halves its rows, so the tree is implicit: node i's children are 2i and 2i + 1 (the
// root is 1) and a node's rows follow from its parent's, which leaves only the boxes to
// store. The two children's boxes are one aligned block (a cache line at 16 axes), which
// a descent reads in one miss, and the blocks of a node's four grandchildren are adjacent,
// so that a descent fetches two levels ahead. Rows are stored in leaf order.
struct SubspaceTree {
  static constexpr size_t kLine = 64;  // bytes: the cache line a block of boxes is aligned to
  size_t axes = 0, width = 0;  // axes split on, and axes a stored box (padded to kLanes)
  size_t leaf_size = 0;
  uint32_t rows = 0;
  std::vector<float> scale;    // width: float a code unit on the axis (RowCodes::scale)
  std::vector<float> mask;     // width: 1 on the tree's axes, 0 in the padding
  std::vector<int8_t> storage; // node -> lo[width], hi[width], from `first` (aligned)
  size_t first = 0;            // offset of node 0's box in `storage`
  size_t nodes = 0;            // node indices (some unused where the tree is not full)

  const int8_t* box(size_t node) const { return &storage[first + node * 2 * width]; }
  int8_t* box(size_t node) { return &storage[first + node * 2 * width]; }
  // The two children's boxes (2 node, 2 node + 1): one block.
  void prefetch_children(size_t node) const {
    if (2 * node + 1 < nodes) prefetch(box(2 * node), 2 * 2 * width);
  }
  // The four grandchildren's boxes (4 node .. 4 node + 3): one block, the next level's.
  void prefetch_grandchildren(size_t node) const {
    if (4 * node + 3 < nodes) prefetch(box(4 * node), 4 * 2 * width);
  }

  // Squared distance from r (padded) to node's box in the tree's axes: a lower bound on
  // the squared distance, in the whole of q, to any row under the node.
  float bound(const float* r, size_t node) const {
    const int8_t* lo = box(node);
    const int8_t* hi = lo + width;
#if defined(__SSE2__)
    __m128 acc[4] = {_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()};
    for (size_t i = 0; i < width; i += index_detail::kLanes) {
      __m128 l[4], h[4];
      index_detail::widen(lo + i, l);
      index_detail::widen(hi + i, h);
      for (int j = 0; j < 4; ++j) {
        const __m128 s = _mm_loadu_ps(&scale[i + 4 * j]), x = _mm_loadu_ps(r + i + 4 * j);
        const __m128 below = _mm_sub_ps(_mm_mul_ps(l[j], s), x), above = _mm_sub_ps(x, _mm_mul_ps(h[j], s));
        const __m128 d = _mm_mul_ps(_mm_max_ps(_mm_max_ps(below, above), _mm_setzero_ps()), _mm_loadu_ps(&mask[i + 4 * j]));
        acc[j] = _mm_add_ps(acc[j], _mm_mul_ps(d, d));
      }
    }
    return index_detail::horizontal_sum(_mm_add_ps(_mm_add_ps(acc[0], acc[1]), _mm_add_ps(acc[2], acc[3])));
#else
    float d2 = 0;
    for (size_t a = 0; a < axes; ++a) {
      const float d = std::max({static_cast<float>(lo[a]) * scale[a] - r[a], r[a] - static_cast<float>(hi[a]) * scale[a], 0.0f});
      d2 += d * d;
    }
    return d2;
#endif
  }

  bool leaf(uint32_t begin, uint32_t end) const { return end - begin <= leaf_size; }
  // Equal halves even when values repeat: the depth is log(n), and the tree implicit.
  static uint32_t middle(uint32_t begin, uint32_t end) { return begin + (end - begin) / 2; }

  // The highest node index of a subtree over `count` rows rooted at `node`.
  size_t last_node(size_t node, uint32_t count) const {
    while (count > leaf_size) node = 2 * node + 1, count -= count / 2;  // the right half is the larger
    return node;
  }

  // Builds node `id` over rows order[begin, end) of Q, permuting `order` into leaf order.
  void build(const std::vector<float>& Q, size_t dim, size_t id, uint32_t begin, uint32_t end, std::vector<uint32_t>& order) {
    int8_t* b = box(id);
    std::vector<float> lo(axes, INFINITY), hi(axes, -INFINITY);
    for (uint32_t i = begin; i < end; ++i)
      for (size_t a = 0; a < axes; ++a) {
        const float v = Q[order[i] * dim + a];
        lo[a] = std::min(lo[a], v), hi[a] = std::max(hi[a], v);
      }
    size_t axis = 0;
    for (size_t a = 0; a < axes; ++a) {
      if (hi[a] - lo[a] > hi[axis] - lo[axis]) axis = a;  // split where the rows spread most
      // One code outwards beyond the rounding: a float division may land either side.
      b[a] = static_cast<int8_t>(std::clamp(std::floor(lo[a] / scale[a]) - 1.0f, -128.0f, 127.0f));
      b[width + a] = static_cast<int8_t>(std::clamp(std::ceil(hi[a] / scale[a]) + 1.0f, -128.0f, 127.0f));
    }
    if (leaf(begin, end)) return;
    const uint32_t mid = middle(begin, end);
    std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                     [&](uint32_t x, uint32_t y) { return Q[x * dim + axis] < Q[y * dim + axis]; });
    build(Q, dim, 2 * id, begin, mid, order);
    build(Q, dim, 2 * id + 1, mid, end, order);
  }

  void build(const std::vector<float>& Q, size_t dim, const std::vector<float>& code_scale, size_t leaf_rows,
             std::vector<uint32_t>& order) {
    width = index_detail::padded(axes);
    leaf_size = leaf_rows;
    rows = static_cast<uint32_t>(order.size());
    scale.assign(width, 0.0f);
    mask.assign(width, 0.0f);
    for (size_t a = 0; a < axes; ++a) scale[a] = code_scale[a], mask[a] = 1.0f;
    nodes = last_node(1, rows) + 1;
    storage.assign(nodes * 2 * width + kLine, 0);
    first = (kLine - reinterpret_cast<uintptr_t>(storage.data()) % kLine) % kLine;
    storage.resize(first + nodes * 2 * width);
    build(Q, dim, 1, 0, rows, order);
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
  RowCodes codes;              // rows as bytes, in leaf order (large maps)
  SubspaceTree sub;            // bounded search (large maps)

  void rotate(const float* in, float* out) const {
    const Eigen::Map<const Eigen::VectorXf> v(in, mean.size());
    Eigen::Map<Eigen::VectorXf>(out, mean.size()).noalias() = basis.transpose().lazyProduct(v - mean);
  }

  // A node waiting in the best-bin-first queue, and its rows.
  struct Pending {
    float bound;
    uint32_t node, begin, end;
    // Nearest bound first; ties (a query inside both children's rounded boxes) in node
    // order, so that the order of the leaves does not depend on the queue's layout.
    bool operator>(const Pending& o) const { return bound > o.bound || (bound == o.bound && node > o.node); }
  };
  // A leaf to rank, with the bound of the queued node its descent started from.
  struct Leaf {
    float start_bound = INFINITY, bound = INFINITY;
    uint32_t begin = 0, end = 0;
  };

  // The next leaf of the best-bin-first order: the nearest queued node, down to its nearer
  // leaf, queueing the farther sides that `worst` does not rule out. False once the queue
  // is empty. The leaf's codes and errors are prefetched: they arrive while the caller
  // ranks the leaf before it.
  bool next_leaf(const float* r, float worst, std::vector<Pending>& queue, Leaf& leaf, size_t& boxes) const {
    if (queue.empty()) return false;
    std::pop_heap(queue.begin(), queue.end(), std::greater<>());
    Pending p = queue.back();
    queue.pop_back();
    leaf.start_bound = p.bound;
    sub.prefetch_grandchildren(p.node);
    while (!sub.leaf(p.begin, p.end)) {
      sub.prefetch_grandchildren(2 * p.node);
      sub.prefetch_grandchildren(2 * p.node + 1);
      const uint32_t mid = SubspaceTree::middle(p.begin, p.end), l = 2 * p.node;
      const Pending left{sub.bound(r, l), l, p.begin, mid}, right{sub.bound(r, l + 1), l + 1, mid, p.end};
      boxes += 2;
      const bool left_first = left.bound <= right.bound;
      const Pending& far = left_first ? right : left;
      if (far.bound < worst) {
        queue.push_back(far);
        std::push_heap(queue.begin(), queue.end(), std::greater<>());
      }
      p = left_first ? left : right;
    }
    leaf.bound = p.bound, leaf.begin = p.begin, leaf.end = p.end;
    // The node the next call pops, queued long ago and out of cache by now: its children's
    // and grandchildren's boxes, which that descent reads first.
    if (!queue.empty()) {
      sub.prefetch_children(queue.front().node);
      sub.prefetch_grandchildren(queue.front().node);
    }
    prefetch(&codes.codes[size_t{p.begin} * codes.width], size_t{p.end - p.begin} * codes.width);
    prefetch(&codes.error[p.begin], size_t{p.end - p.begin} * sizeof(float));
    return true;
  }

  // Best-bin-first: leaves in the order of their boxes' bound, until `budget` rows are
  // ranked or the bound proves the rest farther. A row is ranked by its code; its float
  // distance is taken only when the code, less the row's rounding error, does not already
  // put it beyond the k-th best, so an unbounded search is still exact. The next leaf is
  // found before the current one is ranked, so that its memory is fetched meanwhile: it is
  // found with the k-th best as it was (it may queue a node that the ranking then rules
  // out, which the bound check drops), and the leaves and the result are those of finding
  // each leaf after ranking the one before.
  std::vector<std::pair<float, uint32_t>> bounded_search(const float* rotated, size_t k, SearchCounts* counts) const {
    const size_t dim = q.dim;
    std::vector<float> padded(codes.width, 0.0f);  // the kernels' width, zeros beyond q
    std::copy_n(rotated, dim, padded.data());
    const float* r = padded.data();
    std::vector<uint32_t> kept;  // a leaf's rows whose codes may be within the k best
    kept.reserve(policy.leaf_size);
    KBest best(k);
    const size_t budget = std::max(policy.examined_budget, 8 * k);
    size_t examined = 0, completed = 0, boxes = 0;
    std::vector<Pending> queue;
    queue.reserve(256);
    queue.push_back({sub.bound(r, 1), 1, 0, sub.rows});
    Leaf leaf, next;
    bool more = next_leaf(r, best.worst(), queue, next, boxes);
    while (more && examined < budget) {
      leaf = next;
      more = next_leaf(r, best.worst(), queue, next, boxes);
      if (leaf.start_bound >= best.worst()) {
        if (counts) ++counts->exact_ends;
        break;  // every node left is farther: the result is exact
      }
      if (leaf.bound >= best.worst()) continue;
      kept.clear();
      const float reach = std::sqrt(best.worst());
      for (uint32_t row = leaf.begin; row < leaf.end; ++row) {
        // |r - q| >= |r - code| - error: a row past the k-th best by its code is past it in float.
        const float limit = (reach + codes.error[row]) * (reach + codes.error[row]);
        if (codes.distance2(r, row, limit) >= limit) continue;
        kept.push_back(row);
        prefetch(&q.data[size_t{row} * dim], dim * sizeof(float));
      }
      bool changed = false;
      for (const uint32_t row : kept) {
        changed |= best.offer(distance2(r, &q.data[size_t{row} * dim], dim, best.worst()), row);
      }
      examined += leaf.end - leaf.begin;
      if (changed) completed = examined;
      if (counts) ++counts->leaves, counts->examined += leaf.end - leaf.begin, counts->floats += kept.size();
    }
    if (counts) ++counts->searches, counts->completed += completed, counts->boxes += boxes;
    return best.sorted();
  }
};

PlaceIndex::PlaceIndex(const std::vector<KeyframeDescriptor>& own, const IndexSearchPolicy& policy)
    : impl_(std::make_unique<Impl>()) {
  impl_->policy = policy;
  if (own.empty()) return;
  if (own.size() >= policy.large_from) {
    impl_->policy.leaf_size = policy.large_leaf_size;
    impl_->policy.examined_budget = policy.large_examined_budget;
  }
  if (policy.tree_axes <= 0 || impl_->policy.leaf_size == 0)
    throw std::invalid_argument(own.size() >= policy.large_from
                                    ? "PlaceIndex: tree_axes and large_leaf_size must be > 0 (a map of at least large_from keyframes)"
                                    : "PlaceIndex: tree_axes and leaf_size must be > 0");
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
  impl_->codes.fit(impl_->q.data, impl_->q.dim);
  std::vector<uint32_t> order(own.size());
  std::iota(order.begin(), order.end(), 0u);
  sub.build(impl_->q.data, impl_->q.dim, impl_->codes.scale, impl_->policy.leaf_size, order);
  // Rows into leaf order: a leaf's rows are contiguous.
  std::vector<float> sorted(impl_->q.data.size());
  for (size_t i = 0; i < order.size(); ++i) {
    std::copy_n(&impl_->q.data[order[i] * impl_->q.dim], impl_->q.dim, &sorted[i * impl_->q.dim]);
    impl_->ids[i] = order[i];
  }
  impl_->q.data = std::move(sorted);
  impl_->codes.encode(impl_->q.data);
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
  b += impl_->sub.storage.size();
  b += impl_->codes.codes.size() + (impl_->codes.error.size() + impl_->codes.scale.size()) * sizeof(float);
  return b;
}

namespace {
void check_query(const std::vector<float>& q, size_t dim) {
  if (q.size() != dim)
    throw std::invalid_argument("PlaceIndex: query q has " + std::to_string(q.size()) + " values, index has " +
                                std::to_string(dim));
}
}  // namespace

std::vector<Neighbor> PlaceIndex::knn(const std::vector<float>& q, int k, SearchCounts* counts) const {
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
  for (const auto& [d2, row] : impl_->bounded_search(rotated.data(), n, counts))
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
