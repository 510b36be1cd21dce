// The nearest and second nearest points of a cloud to a query, closer than a bound, exact,
// from a grid of cubic cells: GICP's correspondence search where no neighbour list holds
// the search ball (a fit's first linearisations, and points that moved farther than the
// lists reach), instead of one k-d tree descent a query.
//
// Points are sorted by cell, and the cells of each (x, y) column found through a hash table.
// A query scans the points of the 3 x 3 x 3 cells around its own: one range of the sorted
// points a column, found once and kept while the following queries fall in the same cell (a
// source in leaf order queries one cell several times in a row). The scan's
// nearest and second nearest are the k-d tree's when the second's distance, or the bound
// where fewer than two points are within it, is no farther than the block's nearest face:
// every point outside the block is at least that far. Otherwise, and where two points are
// exactly as near as the nearest (which one the tree keeps depends on its visiting order),
// the caller asks the tree.
#pragma once

#include "core/common/types.hpp"
#include "core/registration/grid_knn.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace frame {

// A thread's block of a NearestTwoGrid: the ranges of the grid's sorted points in the
// 3 x 3 x 3 cells around the last query's cell, reused by its next queries in that cell.
// Belongs to one grid: a block is made for one fit (one target) and thread.
struct NearestTwoBlock {
  static constexpr uint64_t kNone = ~uint64_t{0};
  uint64_t key = kNone;  // the cell it was gathered around
  // One range a column of three cells: their points are consecutive in the grid's order.
  std::array<uint32_t, 9> begin{}, end{};
  int columns = 0;
  Eigen::Vector3f lo = Eigen::Vector3f::Zero(), hi = Eigen::Vector3f::Zero();  // its box
};

enum class GridSearch { kAnswered, kUnproven };

class NearestTwoGrid {
 public:
  // cell_m: the cell edge, > 0. points must outlive the grid.
  NearestTwoGrid(const Cloud& points, float cell_m) {
    using namespace grid_knn_detail;
    const size_t n = points.size();
    if (n == 0 || !(cell_m > 0.0f) || !std::isfinite(cell_m)) return;
    lo_ = points[0];
    Eigen::Vector3f hi = points[0];
    for (const auto& p : points) lo_ = lo_.cwiseMin(p), hi = hi.cwiseMax(p);
    if (!lo_.allFinite() || !hi.allFinite() || !(((hi - lo_) / cell_m).maxCoeff() < static_cast<float>(kMaxCellsPerAxis)))
      return;
    cell_ = cell_m;
    inv_cell_ = 1.0f / cell_m;
    std::vector<std::array<int64_t, 3>> coord(n);
    std::vector<uint64_t> key(n);
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3f c = (points[i] - lo_) * inv_cell_;
      for (int a = 0; a < 3; ++a)
        coord[i][a] = std::clamp<int64_t>(static_cast<int64_t>(std::floor(c[a])), 0, kMaxCell - 1) + 1;
      key[i] = pack(coord[i][0], coord[i][1], coord[i][2]);
    }
    index_ = order_by_cell(coord, key);
    std::vector<uint64_t> cell_keys;
    for (size_t s = 0; s < n; ++s)
      if (s == 0 || key[index_[s]] != key[index_[s - 1]]) cell_keys.push_back(key[index_[s]]), cell_start_.push_back(static_cast<uint32_t>(s));
    cell_start_.push_back(static_cast<uint32_t>(n));
    cell_z_.resize(cell_keys.size());
    for (size_t c = 0; c < cell_keys.size(); ++c) cell_z_[c] = static_cast<uint32_t>(cell_keys[c] & kAxisMask);
    // Columns: runs of cells with one (x, y), in a hash table by that pair.
    size_t columns = 0;
    for (size_t c = 0; c < cell_keys.size(); ++c) columns += c == 0 || (cell_keys[c] >> 21) != (cell_keys[c - 1] >> 21);
    size_t slots = 16;
    while (slots < 2 * columns) slots *= 2;
    slot_mask_ = slots - 1;
    table_.assign(slots, Column{});
    for (size_t c = 0; c < cell_keys.size();) {
      const uint64_t column = cell_keys[c] >> 21;
      size_t e = c + 1;
      while (e < cell_keys.size() && (cell_keys[e] >> 21) == column) ++e;
      size_t h = slot(column);
      while (table_[h].key != Column::kEmpty) h = (h + 1) & slot_mask_;
      table_[h] = Column{column, static_cast<uint32_t>(c), static_cast<uint32_t>(e)};
      c = e;
    }
    xs_.resize(n), ys_.resize(n), zs_.resize(n);
    for (size_t s = 0; s < n; ++s) xs_[s] = points[index_[s]].x(), ys_[s] = points[index_[s]].y(), zs_[s] = points[index_[s]].z();
    gridded_ = true;
  }

  // The nearest point to q closer than sqrt(bound) (*nearest, -1 for none, and its squared
  // distance *sq_dist) and the second nearest's squared distance (*second_sq_dist, bound when
  // there is none closer than that), as nearest_two_within() on a k-d tree of the same
  // points returns them: the tree's float distance (x, y, z summed in that order) and its
  // result-set rule. kUnproven where the block cannot prove it, with *second_sq_dist the
  // tightest bound for the tree's search it knows: a little above the block's second
  // nearest (two real points lie within it, so the tree finds the same two), else bound.
  GridSearch nearest_two(const Eigen::Vector3f& q, float bound, NearestTwoBlock& block, int64_t* nearest, float* sq_dist,
                         float* second_sq_dist) const {
    *second_sq_dist = bound;
    using namespace grid_knn_detail;
    if (!gridded_) return GridSearch::kUnproven;
    std::array<int64_t, 3> at;
    for (int a = 0; a < 3; ++a) {
      const float c = (q[a] - lo_[a]) * inv_cell_;
      // Below the cloud's corner the block's lower columns would not pack; far above it
      // (or NaN) the cells are empty anyway: the tree answers.
      if (!(c >= 0.0f && c < static_cast<float>(kMaxCellsPerAxis))) return GridSearch::kUnproven;
      at[a] = static_cast<int64_t>(std::floor(c)) + 1;
    }
    const uint64_t key = pack(at[0], at[1], at[2]);
    if (key != block.key) gather(at, key, block);
    const float qx = q.x(), qy = q.y(), qz = q.z();
    // The two smallest distances, as values: the second equals the first exactly when the
    // nearest is tied.
    float d1 = std::numeric_limits<float>::infinity(), d2 = d1;
    uint32_t s1 = 0;
    for (int c = 0; c < block.columns; ++c)
      for (uint32_t s = block.begin[static_cast<size_t>(c)]; s < block.end[static_cast<size_t>(c)]; ++s) {
        const float dx = qx - xs_[s], dy = qy - ys_[s], dz = qz - zs_[s];
        const float e = dx * dx + dy * dy + dz * dz;
        if (e < d2) {
          if (e < d1) {
            d2 = d1, d1 = e, s1 = s;
          } else {
            d2 = e;
          }
        }
      }
    const bool found = d1 < bound;
    // What the tree reports as the second's distance: every point nearer than it must lie
    // in the block.
    const float second = d2 < bound ? d2 : bound;
    const float face = std::max(0.0f, ((q - block.lo).cwiseMin(block.hi - q)).minCoeff() - kFaceMargin * cell_);
    if ((found && d1 == d2) || !(second <= face * face)) {
      if (d2 < bound) *second_sq_dist = std::min(bound, kBoundSlack * d2 + kBoundFloor);
      return GridSearch::kUnproven;
    }
    *second_sq_dist = second;
    *nearest = found ? static_cast<int64_t>(index_[s1]) : -1;
    if (found) *sq_dist = d1;
    return GridSearch::kAnswered;
  }

 private:
  struct Column {
    static constexpr uint64_t kEmpty = ~uint64_t{0};
    uint64_t key = kEmpty;  // x << 21 | y
    uint32_t begin = 0, end = 0;  // its cells
  };
  size_t slot(uint64_t column) const {
    return static_cast<size_t>((column * 0x9E3779B97F4A7C15ull) >> 40) & slot_mask_;
  }

  void gather(const std::array<int64_t, 3>& at, uint64_t key, NearestTwoBlock& block) const {
    block.key = key;
    block.columns = 0;
    const uint32_t z_lo = static_cast<uint32_t>(at[2] - 1), z_hi = static_cast<uint32_t>(at[2] + 1);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy) {
        const uint64_t column = (static_cast<uint64_t>(at[0] + dx) << 21) | static_cast<uint64_t>(at[1] + dy);
        size_t h = slot(column);
        while (table_[h].key != column && table_[h].key != Column::kEmpty) h = (h + 1) & slot_mask_;
        if (table_[h].key != column) continue;
        uint32_t c = table_[h].begin;
        const uint32_t c_end = table_[h].end;
        while (c < c_end && cell_z_[c] < z_lo) ++c;
        uint32_t e = c;
        while (e < c_end && cell_z_[e] <= z_hi) ++e;
        if (e == c) continue;
        block.begin[static_cast<size_t>(block.columns)] = cell_start_[c];
        block.end[static_cast<size_t>(block.columns)] = cell_start_[e];
        ++block.columns;
      }
    // The block [at - 1, at + 2) cells on every axis, in metres.
    for (int a = 0; a < 3; ++a) {
      block.lo[a] = lo_[a] + static_cast<float>(at[a] - 2) * cell_;
      block.hi[a] = lo_[a] + static_cast<float>(at[a] + 1) * cell_;
    }
  }

  bool gridded_ = false;
  float cell_ = 0.0f, inv_cell_ = 0.0f;
  Eigen::Vector3f lo_ = Eigen::Vector3f::Zero();
  std::vector<uint32_t> index_;       // point indices by cell
  std::vector<uint32_t> cell_start_;  // into index_, one past the end last
  std::vector<uint32_t> cell_z_;      // each cell's z coordinate
  std::vector<Column> table_;         // open addressing, linear probing
  size_t slot_mask_ = 0;
  std::vector<float> xs_, ys_, zs_;   // coordinates in index_ order
};

}  // namespace frame
