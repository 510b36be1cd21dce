// The k nearest neighbours of every point of a cloud, exact, from a grid of cubic cells
// instead of one k-d tree search a point.
//
// Points are sorted by cell. All the points of a cell share their candidates: the points of
// the 3 x 3 x 3 cells around it, gathered once into a contiguous buffer, so a query is a
// linear scan of squared distances (no tree descent, no branch per node). The scan's k best
// are the true k nearest when the k-th is no farther than the block's nearest face (every
// point outside the block is at least that far). Otherwise the cells of the layer around the
// block that are nearer than the k-th are scanned too, which proves the answer when the k-th
// is no farther than the layer's outer face. Otherwise the query falls back to the k-d tree,
// pruned from the start by the scan's k-th distance (an upper bound: k real points lie
// within it), so the answer is always the tree's, in the tree's order (ascending distance;
// among exactly equal distances the order, and which one is k-th, may differ).
#pragma once

#include "core/common/thread_policy.hpp"
#include "core/common/types.hpp"
#include "core/registration/kdtree.hpp"

#include <omp.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <utility>
#include <vector>

namespace frame {

namespace grid_knn_detail {

// Cell coordinates packed in 64 bits, 21 bits an axis, z lowest: the three cells of a column
// (x, y, z - 1 .. z + 1) are consecutive keys. Coordinates count from the cloud's lower
// corner, offset by one so that the column of x - 1 never goes below zero.
inline uint64_t pack(uint64_t x, uint64_t y, uint64_t z) { return (x << 42) | (y << 21) | z; }
constexpr int64_t kMaxCell = (int64_t{1} << 21) - 2;
constexpr uint64_t kAxisMask = (uint64_t{1} << 21) - 1;  // one axis of a key, z at the bottom

// A query the 3 x 3 x 3 block cannot prove is completed from the layer of cells around it,
// this many cells from the query's own on every axis (5 x 5 x 5 cells), before the tree.
constexpr int kLayerReach = 2;
constexpr int kLayerCells = 2 * kLayerReach + 1;

// Cells a cloud's extent may span on an axis: beyond it (a cloud kilometres wide) every query
// goes to the tree.
constexpr int64_t kMaxCellsPerAxis = int64_t{1} << 20;

// The cell edge is the sampled k-th neighbour distance at this quantile: the block around a
// point reaches at least one edge in every direction, so about this share of the queries is
// answered by the block and the rest by the (pruned) tree. Higher: fewer fall-backs, more
// candidates a query.
constexpr double kCellQuantile = 0.75;
constexpr size_t kCellSamples = 64;  // k-d tree queries that choose the cell edge

// The first guess of a query's k-th squared distance: the previous query's, times this.
// Consecutive queries are in one cell, a fraction of a neighbourhood apart.
constexpr float kGuessWidening = 1.3f;
// Tried before it: a little wider than the previous query's k-th. When it holds k candidates
// (most queries) they are fewer than the wider guess keeps, and the ranking's cost grows
// with the square of their count.
constexpr float kTightGuessWidening = 1.1f;

// The face distance is shrunk by this much of a cell: a point's cell comes from a float
// floor(), which may put a point a rounding error outside its cell.
constexpr float kFaceMargin = 1e-4f;

// Widened fall-back bound: float rounding must not exclude the k-th neighbour (the search
// admits distances strictly below the bound).
constexpr float kBoundSlack = 1.0f + 1e-4f;
constexpr float kBoundFloor = 1e-10f;  // m^2: duplicates (bound 0) still find themselves

// Counting sorts need a count a cell of an axis: beyond this many cells on an axis (or more
// than the points, which would make the counts the larger cost) a comparison sort is used.
constexpr int64_t kMaxCountingSortCells = int64_t{1} << 16;

// Point indices ordered by key, ties by index (the order of a sort of (key, index) pairs).
// The keys pack the cell coordinates x, y, z from the most significant bits down, so that
// order is three stable counting sorts of the coordinates, z first: linear in the points,
// where the comparison sort was a third of the grid's time.
inline std::vector<uint32_t> order_by_cell(const std::vector<std::array<int64_t, 3>>& coord,
                                           const std::vector<uint64_t>& key) {
  const size_t n = coord.size();
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::array<int64_t, 3> cells{0, 0, 0};  // one past the largest coordinate of each axis
  for (const auto& c : coord)
    for (int a = 0; a < 3; ++a) cells[a] = std::max(cells[a], c[a] + 1);
  const int64_t widest = std::max({cells[0], cells[1], cells[2]});
  if (widest > kMaxCountingSortCells || widest > static_cast<int64_t>(n)) {
    std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return key[a] < key[b] || (key[a] == key[b] && a < b); });
    return order;
  }
  std::vector<uint32_t> next(n), count;
  for (int a = 2; a >= 0; --a) {
    count.assign(static_cast<size_t>(cells[a]) + 1, 0u);
    for (const auto& c : coord) ++count[static_cast<size_t>(c[a]) + 1];
    for (size_t v = 1; v < count.size(); ++v) count[v] += count[v - 1];
    for (const uint32_t i : order) next[count[static_cast<size_t>(coord[i][a])]++] = i;
    order.swap(next);
  }
  return order;
}

// Up to this many candidates left after the distance bound (k = 20 leaves 20-30 for most
// queries), the k nearest are found by ranking (smallest_by_rank): quadratic in the
// candidates, so beyond it by insertion.
constexpr size_t kMaxRankedCandidates = 48;
// The ranking's buffer is padded with +inf to a multiple of this (eight floats: one AVX
// register, two SSE ones), so its count loop has no scalar remainder.
constexpr size_t kRankPadding = 8;

// The place of each of d[0..n) in the order a stable insertion of d[0], d[1], ... would
// keep them (ascending; an equal distance after the earlier one): the number of distances
// before it in that order. A distance's count of smaller ones is a loop of compares that
// vectorises, where insertion's shifts and mispredicted loop exits were most of the scan's
// time; places that collide (equal distances) are then counted again with the earlier of
// equal distances first. d must have room for n rounded up to kRankPadding, which is filled
// with +inf. Returns min(k, n), or 0 when some distance is NaN (no order: the caller inserts).
inline size_t smallest_by_rank(float* d, size_t n, size_t k, uint32_t* place) {
  const size_t padded = kRankPadding * ((n + kRankPadding - 1) / kRankPadding);
  uint32_t nan = 0;  // not a bool: the loop then vectorises
  for (size_t a = 0; a < n; ++a) nan |= d[a] != d[a] ? 1u : 0u;
  if (nan) return 0;
  std::fill(d + n, d + padded, std::numeric_limits<float>::infinity());
  // Without equal distances the counts are the places 0 .. n - 1, which sum to n (n - 1) / 2;
  // equal distances share the smallest of their places, so the sum is less.
  size_t sum = 0;
  for (size_t a = 0; a < n; ++a) {
    const float x = d[a];
    uint32_t r = 0;
    for (size_t b = 0; b < padded; ++b) r += d[b] < x ? 1u : 0u;
    place[a] = r;
    sum += r;
  }
  if (sum != n * (n - 1) / 2) {
    for (size_t a = 0; a < n; ++a) {
      const float x = d[a];
      uint32_t r = 0;
      for (size_t b = 0; b < a; ++b) r += d[b] == x ? 1u : 0u;
      place[a] += r;
    }
  }
  return std::min(k, n);
}

// Writes to sel, ascending, the indices j of d[0..m) with d[j] < limit and returns how many.
// sel must have room for m. A compare and a store a candidate whose count depends on the
// previous one, a serial chain over the hundred candidates of a block; with SSE2, four
// candidates at a time: their compare mask picks the indices to store from a table.
inline size_t select_below(const float* d, size_t m, float limit, uint32_t* sel) {
  size_t kept = 0, j = 0;
#if defined(__SSE2__)
  // For each 4-bit mask, the lanes whose bit is set, lowest first (the rest are never kept).
  alignas(16) static constexpr uint32_t kLanes[16][4] = {
      {0, 0, 0, 0}, {0, 0, 0, 0}, {1, 0, 0, 0}, {0, 1, 0, 0}, {2, 0, 0, 0}, {0, 2, 0, 0}, {1, 2, 0, 0}, {0, 1, 2, 0},
      {3, 0, 0, 0}, {0, 3, 0, 0}, {1, 3, 0, 0}, {0, 1, 3, 0}, {2, 3, 0, 0}, {0, 2, 3, 0}, {1, 2, 3, 0}, {0, 1, 2, 3}};
  static constexpr uint8_t kBits[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
  const __m128 lim = _mm_set1_ps(limit);
  // kept <= j: the four stored lanes stay below m.
  for (; j + 4 <= m; j += 4) {
    const int mask = _mm_movemask_ps(_mm_cmplt_ps(_mm_loadu_ps(d + j), lim));
    const __m128i lanes = _mm_add_epi32(_mm_load_si128(reinterpret_cast<const __m128i*>(kLanes[mask])),
                                        _mm_set1_epi32(static_cast<int>(j)));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(sel + kept), lanes);
    kept += kBits[mask];
  }
#endif
  for (; j < m; ++j) {
    sel[kept] = static_cast<uint32_t>(j);
    kept += d[j] < limit ? 1 : 0;
  }
  return kept;
}

// Cells a thread takes at a time: threads take chunks as they become free, so one that the
// machine's load holds back does not make the other wait (a few hundred cells are a few
// thousand points, dozens of chunks a cloud).
constexpr int64_t kCellsPerChunk = 256;

}  // namespace grid_knn_detail

// The k nearest neighbours of every point of a cloud, cell by cell: build once, then visit
// all cells (for_each_knn) or only those whose points are needed (a GICP cloud's
// covariances on first use). A point's neighbours do not depend on which other cells are
// visited, nor in which order: the previous query only bounds the scan, and every bound
// keeps all candidates up to the k-th.
class KnnGrid {
 public:
  // tree must be built on points, or on a reordering of them: tree_to_point[t] is then the
  // point at the tree's index t (nullptr: the same order). Both must outlive the grid.
  KnnGrid(const Cloud& points, const KdTree& tree, size_t k, const uint32_t* tree_to_point = nullptr)
      : points_(points), tree_(tree), k_(k), tree_to_point_(tree_to_point) {
    using namespace grid_knn_detail;
    const size_t n_pts = points.size();
    if (n_pts == 0 || k == 0) return;
    // The cell edge, from a sample of k-d tree queries spread over the cloud.
    std::vector<float> sample;
    {
      std::vector<uint32_t> idx(k);
      std::vector<float> d2(k);
      const size_t step = std::max<size_t>(1, n_pts / kCellSamples);
      for (size_t i = 0; i < n_pts; i += step) {
        const size_t n = knn(tree, points[i], k, idx.data(), d2.data());
        if (n == k) sample.push_back(d2[k - 1]);
      }
    }
    lo_ = points[0];
    Eigen::Vector3f hi = points[0];
    for (const auto& p : points) lo_ = lo_.cwiseMin(p), hi = hi.cwiseMax(p);
    if (!sample.empty()) {
      const size_t q = std::min(sample.size() - 1, static_cast<size_t>(kCellQuantile * sample.size()));
      std::nth_element(sample.begin(), sample.begin() + static_cast<std::ptrdiff_t>(q), sample.end());
      cell_ = std::sqrt(sample[q]);
    }
    gridded_ = cell_ > 0.0f && std::isfinite(cell_) && lo_.allFinite() && hi.allFinite() &&
               ((hi - lo_) / cell_).maxCoeff() < static_cast<float>(kMaxCellsPerAxis);
    if (!gridded_) return;
    const float inv = 1.0f / cell_;
    // Points sorted by cell, with their coordinates in arrays of their own (the scan reads
    // x, y and z of consecutive candidates).
    coord_.resize(n_pts);
    std::vector<uint64_t> key(n_pts);
    for (size_t i = 0; i < n_pts; ++i) {
      const Eigen::Vector3f c = (points[i] - lo_) * inv;
      for (int a = 0; a < 3; ++a)
        coord_[i][a] = std::clamp<int64_t>(static_cast<int64_t>(std::floor(c[a])), 0, kMaxCell - 1) + 1;
      key[i] = pack(coord_[i][0], coord_[i][1], coord_[i][2]);
    }
    order_ = order_by_cell(coord_, key);
    cell_of_.resize(n_pts);
    for (size_t s = 0; s < n_pts; ++s) {
      if (s == 0 || key[order_[s]] != key[order_[s - 1]]) cell_keys_.push_back(key[order_[s]]), cell_start_.push_back(static_cast<uint32_t>(s));
      cell_of_[order_[s]] = static_cast<uint32_t>(cell_keys_.size() - 1);
    }
    cell_start_.push_back(static_cast<uint32_t>(n_pts));
    xs_.resize(n_pts), ys_.resize(n_pts), zs_.resize(n_pts);
    for (size_t s = 0; s < n_pts; ++s) xs_[s] = points[order_[s]].x(), ys_[s] = points[order_[s]].y(), zs_[s] = points[order_[s]].z();
  }

  // Cells to visit: where the grid could not be built (no neighbourhood scale, a cloud
  // kilometres wide), every point is a cell of its own, answered by the tree.
  size_t cells() const { return gridded_ ? cell_keys_.size() : points_.size(); }
  uint32_t cell_of(size_t point) const { return gridded_ ? cell_of_[point] : static_cast<uint32_t>(point); }

  // Calls visit(i, indices, sq_dists, n) once for every point i of the cells list[0..n)
  // (ascending, no repeats; list = nullptr: all cells) with its n nearest neighbours
  // (n = min(k, size); the point itself included), ascending by distance, as
  // knn(tree, points[i], k, ...) returns them. visit runs on the OpenMP threads (threads =
  // 0: default); the buffers are valid during the call only.
  template <class Visit>
  void visit_cells(const uint32_t* list, size_t n_list, int threads, Visit&& visit) const {
    visit_cells(list, n_list, threads, [](size_t) { return true; }, std::forward<Visit>(visit));
  }
  // The same for the points i of those cells with wanted(i) only.
  template <class Wanted, class Visit>
  void visit_cells(const uint32_t* list, size_t n_list, int threads, Wanted&& wanted, Visit&& visit) const {
    using namespace grid_knn_detail;
    const size_t k = k_;
    const Cloud& points = points_;
    if (points.empty() || k == 0) return;
    const int nt = threads_or_default(threads);
    const int64_t n_visit = static_cast<int64_t>(list ? n_list : cells());
    if (!gridded_) {
#pragma omp parallel num_threads(nt) if (n_visit > 1)
      {
        std::vector<uint32_t> idx(k);
        std::vector<float> d2(k);
        size_t by_tree = 0;
#pragma omp for schedule(static)
        for (int64_t v = 0; v < n_visit; ++v) {
          const size_t i = list ? list[v] : static_cast<size_t>(v);
          if (!wanted(i)) continue;
          const size_t n = tree_knn(points[i], k, idx.data(), d2.data());
          ++by_tree;
          visit(i, idx.data(), d2.data(), n);
        }
#pragma omp atomic
        answered_by_tree_ += by_tree;
      }
      return;
    }
    const auto& coord = coord_;
    const auto& order = order_;
    const auto& cell_keys = cell_keys_;
    const auto& cell_start = cell_start_;
    const auto& xs = xs_;
    const auto& ys = ys_;
    const auto& zs = zs_;
    const Eigen::Vector3f lo = lo_;
    const float cell = cell_;
#pragma omp parallel num_threads(nt) if (n_visit > 1)
  {
    std::vector<uint32_t> cand;  // positions in `order` of the block's points
    std::vector<float> cx, cy, cz, cd;
    // One more than k: the ranking puts the candidates placed k-th or later in the last.
    std::vector<uint32_t> best_i(k + 1), idx(k);
    std::vector<float> best_d(k + 1), d2(k);
    std::vector<uint32_t> sel;  // candidates kept
    std::vector<float> kd(kRankPadding * ((kMaxRankedCandidates + kRankPadding - 1) / kRankPadding));
    std::vector<uint32_t> rank(kd.size());
    size_t prev_n = 0;       // the last query's neighbour count,
    float prev_kth = 0.0f;   // its k-th squared distance
    Eigen::Vector3f prev_q = Eigen::Vector3f::Zero();  // and its point
    size_t by_layer = 0, by_tree = 0;  // queries answered by the layer, by the tree
    // Column pointers (one per dx, dy): the first cell at or after the column's lowest key.
    // Over cells in ascending key order each column's lowest key ascends too, so a pointer
    // only moves forward within a run of consecutive cells; they are found anew wherever a
    // run starts (a chunk a thread takes, a gap in the list).
    std::array<size_t, 9> column{};
    int64_t last_cell = -2;
#pragma omp for schedule(dynamic, kCellsPerChunk)
    for (int64_t v = 0; v < n_visit; ++v) {
      const int64_t c = list ? static_cast<int64_t>(list[v]) : v;
      const bool first = c != last_cell + 1;
      last_cell = c;
      const uint32_t s0 = cell_start[static_cast<size_t>(c)], s1 = cell_start[static_cast<size_t>(c) + 1];
      const auto& at = coord[order[s0]];
      // A column's cells are consecutive in `order`: its candidates are one range of it, and
      // their coordinates are copied range by range.
      std::array<uint32_t, 9> range_lo, range_hi;
      size_t m = 0;
      for (int dx = -1, col = 0; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy, ++col) {
          const uint64_t kx = static_cast<uint64_t>(at[0] + dx), ky = static_cast<uint64_t>(at[1] + dy);
          const uint64_t klo = pack(kx, ky, static_cast<uint64_t>(at[2] - 1)), khi = pack(kx, ky, static_cast<uint64_t>(at[2] + 1));
          size_t& p = column[static_cast<size_t>(col)];
          if (first) p = static_cast<size_t>(std::lower_bound(cell_keys.begin(), cell_keys.end(), klo) - cell_keys.begin());
          while (p < cell_keys.size() && cell_keys[p] < klo) ++p;
          size_t e = p;
          while (e < cell_keys.size() && cell_keys[e] <= khi) ++e;
          range_lo[static_cast<size_t>(col)] = cell_start[p], range_hi[static_cast<size_t>(col)] = cell_start[e];
          m += cell_start[e] - cell_start[p];
        }
      cand.resize(m), cx.resize(m), cy.resize(m), cz.resize(m), cd.resize(m), sel.resize(m);
      for (size_t col = 0, j = 0; col < 9; ++col) {
        const uint32_t b = range_lo[col], e = range_hi[col];
        std::iota(cand.begin() + static_cast<std::ptrdiff_t>(j), cand.begin() + static_cast<std::ptrdiff_t>(j + (e - b)), b);
        std::copy(xs.begin() + b, xs.begin() + e, cx.begin() + static_cast<std::ptrdiff_t>(j));
        std::copy(ys.begin() + b, ys.begin() + e, cy.begin() + static_cast<std::ptrdiff_t>(j));
        std::copy(zs.begin() + b, zs.begin() + e, cz.begin() + static_cast<std::ptrdiff_t>(j));
        j += e - b;
      }
      // The block [at - 1, at + 2) cells on every axis, in metres.
      Eigen::Vector3f block_lo, block_hi;
      for (int a = 0; a < 3; ++a) {
        block_lo[a] = lo[a] + static_cast<float>(at[a] - 2) * cell;
        block_hi[a] = lo[a] + static_cast<float>(at[a] + 1) * cell;
      }
      for (uint32_t s = s0; s < s1; ++s) {
        const uint32_t i = order[s];
        if (!wanted(i)) continue;
        const float qx = xs[s], qy = ys[s], qz = zs[s];
        for (size_t j = 0; j < m; ++j) {
          const float dx = cx[j] - qx, dy = cy[j] - qy, dz = cz[j] - qz;
          cd[j] = dx * dx + dy * dy + dz * dz;
        }
        // The previous query's k neighbours all lie within sqrt(prev_kth) of it, so within
        // sqrt(prev_kth) + |q - prev_q| of this point (triangle inequality; widened for float
        // rounding): only the candidates closer than that can be among the k nearest (one
        // distance a query, not the k neighbours' gathered from the cloud). A tighter
        // guess is tried first, the previous query's k-th distance a little widened (nearby
        // points have about the same): when at least k candidates are closer than the guess,
        // the k nearest are among them. When fewer than k of the block are within the bound
        // (those k neighbours were not all in the block), all candidates are kept.
        size_t kept_c = 0;
        float bound = std::numeric_limits<float>::infinity();
        if (prev_n == k) {
          const float reach = std::sqrt(prev_kth) + (Eigen::Vector3f(qx, qy, qz) - prev_q).norm();
          bound = kBoundSlack * reach * reach + kBoundFloor;
          const float tight = std::min(bound, kTightGuessWidening * prev_kth);
          kept_c = select_below(cd.data(), m, tight, sel.data());
          const float guess = std::min(bound, kGuessWidening * prev_kth);
          if (kept_c < k && tight < guess) kept_c = select_below(cd.data(), m, guess, sel.data());
          if (kept_c < k && guess < bound) kept_c = select_below(cd.data(), m, bound, sel.data());
        }
        if (kept_c < k) {
          kept_c = m;
          std::iota(sel.begin(), sel.begin() + static_cast<std::ptrdiff_t>(m), 0u);
        }
        // The k smallest: ranked by compares when there are few, else by insertion.
        size_t kept = 0;
        if (kept_c <= kMaxRankedCandidates) {
          for (size_t jj = 0; jj < kept_c; ++jj) kd[jj] = cd[sel[jj]];
          kept = smallest_by_rank(kd.data(), kept_c, k, rank.data());
          if (kept) {
            // Without a branch on the place (kept or not: a coin toss for the predictor).
            for (size_t jj = 0; jj < kept_c; ++jj) {
              const size_t r = std::min<size_t>(rank[jj], k);
              best_d[r] = kd[jj], best_i[r] = order[cand[sel[jj]]];
            }
          }
        }
        if (!kept) {
          // By insertion (nanoflann's KNNResultSet order: a distance equal to one kept goes
          // after it).
          for (size_t jj = 0; jj < kept_c; ++jj) {
            const size_t j = sel[jj];
            const float d = cd[j];
            if (kept == k && !(d < best_d[k - 1])) continue;
            size_t pos = kept < k ? kept++ : k - 1;
            while (pos > 0 && best_d[pos - 1] > d) {
              best_d[pos] = best_d[pos - 1];
              best_i[pos] = best_i[pos - 1];
              --pos;
            }
            best_d[pos] = d;
            best_i[pos] = order[cand[j]];
          }
        }
        const Eigen::Vector3f q(qx, qy, qz);
        const float face = std::max(0.0f, ((q - block_lo).cwiseMin(block_hi - q)).minCoeff() - kFaceMargin * cell);
        if (kept == k && best_d[k - 1] <= face * face) {
          visit(static_cast<size_t>(i), best_i.data(), best_d.data(), k);
          prev_q = q;
          prev_n = k;
          prev_kth = best_d[k - 1];
          continue;
        }
        if (kept == k && extend_to_layer(q, at, k, best_d.data(), best_i.data())) {
          ++by_layer;
          visit(static_cast<size_t>(i), best_i.data(), best_d.data(), k);
          prev_q = q;
          prev_n = k;
          prev_kth = best_d[k - 1];
          continue;
        }
        ++by_tree;
        // Pruned from the start by the tightest bound known: the block's k-th, or where the
        // block holds fewer than k points, the previous query's neighbours' (k real points
        // within it).
        if (kept == k) bound = kBoundSlack * best_d[k - 1] + kBoundFloor;
        const size_t n = std::isfinite(bound) ? tree_knn_within(points[i], k, bound, idx.data(), d2.data())
                                              : tree_knn(points[i], k, idx.data(), d2.data());
        visit(static_cast<size_t>(i), idx.data(), d2.data(), n);
        prev_q = q;
        prev_n = n;
        prev_kth = n ? d2[n - 1] : 0.0f;
      }
    }
#pragma omp atomic
    answered_by_layer_ += by_layer;
#pragma omp atomic
    answered_by_tree_ += by_tree;
  }
  }

  // Queries answered so far (every visit_cells call) by the cells around the 3 x 3 x 3 block
  // and by the k-d tree; the others were proven by the block alone.
  size_t answered_by_layer() const { return answered_by_layer_; }
  size_t answered_by_tree() const { return answered_by_tree_; }

 private:
  // The block's k best (best_d ascending, k of them) completed with the points of the layer
  // of cells around the block (the 5 x 5 x 5 cells around q's less the 3 x 3 x 3 ones)
  // that may be nearer to q than the block's k-th: a neighbourhood wider than the block is
  // usually a little wider only, on the side of one or two of its faces, so a few cells of
  // the layer hold what the tree would add. True when that proves the answer (the block's
  // k-th is no farther than the layer's outer face: every point beyond it is at least that
  // far); false, with best_d and best_i unchanged, when the tree must answer. (A block
  // with fewer than k points is a sparse neighbourhood, mostly wider than the layer too:
  // scanning the layer for it cost more than the tree queries it saved.)
  bool extend_to_layer(const Eigen::Vector3f& q, const std::array<int64_t, 3>& at, size_t k, float* best_d,
                       uint32_t* best_i) const {
    using namespace grid_knn_detail;
    const float margin = kFaceMargin * cell_;
    // Cell c of an axis spans [lo + (c - 1) cell, lo + c cell); the layer's outer faces are
    // those of cells at - kLayerReach and at + kLayerReach.
    float face = std::numeric_limits<float>::infinity();
    for (int a = 0; a < 3; ++a) {
      const float outer_lo = lo_[a] + static_cast<float>(at[a] - 1 - kLayerReach) * cell_;
      const float outer_hi = lo_[a] + static_cast<float>(at[a] + kLayerReach) * cell_;
      face = std::min(face, std::min(q[a] - outer_lo, outer_hi - q[a]));
    }
    face = std::max(0.0f, face - margin);
    if (!(best_d[k - 1] <= face * face)) return false;
    // A cell of the layer can hold one of the k nearest only when it is nearer than the
    // block's k-th (widened as the tree's bound is): its squared gap to q, axis by axis.
    const float reach = kBoundSlack * best_d[k - 1] + kBoundFloor;
    float gap_sq[3][kLayerCells];
    for (int a = 0; a < 3; ++a)
      for (int d = -kLayerReach; d <= kLayerReach; ++d) {
        const float slab_lo = lo_[a] + static_cast<float>(at[a] + d - 1) * cell_;
        const float slab_hi = slab_lo + cell_;
        const float g = std::max(0.0f, std::max(slab_lo - q[a], q[a] - slab_hi) - margin);
        gap_sq[a][d + kLayerReach] = g * g;
      }
    const float qx = q.x(), qy = q.y(), qz = q.z();
    for (int dx = -kLayerReach; dx <= kLayerReach; ++dx)
      for (int dy = -kLayerReach; dy <= kLayerReach; ++dy) {
        const float gap_xy = gap_sq[0][dx + kLayerReach] + gap_sq[1][dy + kLayerReach];
        // Coordinates start at 1: a column below it is empty (and would not pack).
        if (!(gap_xy < reach) || at[0] + dx < 1 || at[1] + dy < 1) continue;
        const bool inner_column = std::abs(dx) <= 1 && std::abs(dy) <= 1;  // its middle was scanned
        auto needed = [&](int dz) {
          return !(inner_column && std::abs(dz) <= 1) && at[2] + dz >= 1 && gap_xy + gap_sq[2][dz + kLayerReach] < reach;
        };
        int z0 = kLayerReach + 1, z1 = -kLayerReach - 1;
        for (int dz = -kLayerReach; dz <= kLayerReach; ++dz)
          if (needed(dz)) z0 = std::min(z0, dz), z1 = std::max(z1, dz);
        if (z0 > z1) continue;
        const uint64_t kx = static_cast<uint64_t>(at[0] + dx), ky = static_cast<uint64_t>(at[1] + dy);
        const uint64_t klo = pack(kx, ky, static_cast<uint64_t>(at[2] + z0)), khi = pack(kx, ky, static_cast<uint64_t>(at[2] + z1));
        for (size_t p = static_cast<size_t>(std::lower_bound(cell_keys_.begin(), cell_keys_.end(), klo) - cell_keys_.begin());
             p < cell_keys_.size() && cell_keys_[p] <= khi; ++p) {
          if (!needed(static_cast<int>(static_cast<int64_t>(cell_keys_[p] & kAxisMask) - at[2]))) continue;
          for (uint32_t s = cell_start_[p]; s < cell_start_[p + 1]; ++s) {
            const float ex = xs_[s] - qx, ey = ys_[s] - qy, ez = zs_[s] - qz;
            const float d = ex * ex + ey * ey + ez * ez;
            if (!(d < best_d[k - 1])) continue;
            // Inserted as the block's candidates are (an equal distance after the one kept).
            size_t pos = k - 1;
            while (pos > 0 && best_d[pos - 1] > d) {
              best_d[pos] = best_d[pos - 1];
              best_i[pos] = best_i[pos - 1];
              --pos;
            }
            best_d[pos] = d;
            best_i[pos] = order_[s];
          }
        }
      }
    return true;
  }

  // The tree's answers, as indices into points_.
  size_t tree_knn(const Eigen::Vector3f& q, size_t k, uint32_t* idx, float* d2) const {
    return to_points(knn(tree_, q, k, idx, d2), idx);
  }
  size_t tree_knn_within(const Eigen::Vector3f& q, size_t k, float bound_sq, uint32_t* idx, float* d2) const {
    return to_points(knn_within(tree_, q, k, bound_sq, idx, d2), idx);
  }
  size_t to_points(size_t n, uint32_t* idx) const {
    if (tree_to_point_)
      for (size_t j = 0; j < n; ++j) idx[j] = tree_to_point_[idx[j]];
    return n;
  }

  const Cloud& points_;
  const KdTree& tree_;
  size_t k_;
  const uint32_t* tree_to_point_;
  bool gridded_ = false;
  float cell_ = 0.0f;
  Eigen::Vector3f lo_ = Eigen::Vector3f::Zero();
  std::vector<std::array<int64_t, 3>> coord_;
  std::vector<uint32_t> order_;       // point indices by cell
  std::vector<uint32_t> cell_of_;     // each point's cell
  std::vector<uint64_t> cell_keys_;   // one a cell, ascending
  std::vector<uint32_t> cell_start_;  // into order_, one past the end last
  std::vector<float> xs_, ys_, zs_;   // coordinates in order_
  mutable size_t answered_by_layer_ = 0, answered_by_tree_ = 0;
};

// Calls visit(i, indices, sq_dists, n) once for every point i of `points` with its n nearest
// neighbours (n = min(k, size); the point itself included), ascending by distance, as
// knn(tree, points[i], k, ...) returns them. tree must be built on points. visit runs on the
// OpenMP threads (threads = 0: default); the buffers are valid during the call only.
template <class Visit>
void for_each_knn(const Cloud& points, const KdTree& tree, size_t k, int threads, Visit&& visit) {
  if (points.empty() || k == 0) return;
  KnnGrid(points, tree, k).visit_cells(nullptr, 0, threads, std::forward<Visit>(visit));
}

}  // namespace frame
