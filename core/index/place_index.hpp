// The egocentric place index: nearest own q vectors to a peer's q, in their principal axes.
#pragma once

#include "core/common/types.hpp"

#include <cstddef>
#include <memory>
#include <vector>

namespace frame {

struct Neighbor {
  int index = -1;      // into the vectors the index was built from
  float distance = 0;  // Euclidean
};

// How a query searches. Up to `exact_up_to` keyframes the search is exact (a k-d tree over
// all of q, nanoflann). Above, it is a best-bin-first search of a k-d tree over the first
// `tree_axes` principal axes that stops after examining `examined_budget` keyframes (or
// 8 k, if larger): its cost is bounded by log(n) node visits a leaf plus a budget
// independent of the map, where an exact search in 64 dimensions grows almost linearly
// (bench/bench_scale). A keyframe is examined by its q coded in one byte a coordinate
// (core/index/row_codes.hpp), and its float distance is taken only when the code, less its
// rounding, does not already place it beyond the k-th best. The search is still exact
// whenever it ends before the budget (the tree's bound proves the rest farther).
struct IndexSearchPolicy {
  // Robots' maps below this are searched exactly: every scoreboard and test map (up to a few
  // thousand keyframes) gets the same candidates as before, and 4096 keyframes take ~10 us.
  size_t exact_up_to = 4096;
  int tree_axes = 16;               // principal axes the approximate tree splits on
  size_t leaf_size = 16;            // keyframes a leaf
  size_t examined_budget = 1024;    // keyframes ranked in full q a query (recall vs time: bench_scale)
  // From `large_from` keyframes these two replace leaf_size and examined_budget. In a map
  // of 1M keyframes (codes 64 MB, floats 256 MB) a query's time follows the leaves it
  // visits (each a descent and a block of rows from memory) more than its rows: leaves of
  // 32 rows and 1792 rows a query visit 59 leaves instead of 68, take about the time of 16
  // and 1024 (0.92-1.35x in 9 alternated pairs, median 0.95x: bench_scale's policy 1
  // against 2 and a driver) and raise the recall against brute force from 0.976 to 0.990.
  // At 100k keyframes (codes 6.4 MB) the same is 1.02-1.08x slower (recall 0.9996
  // against 0.9988) and at 10k 1.1x, so the switch lies above 100k; 300k is about the
  // geometric middle of 100k and 1M.
  size_t large_from = 300000;
  size_t large_leaf_size = 32;
  size_t large_examined_budget = 1792;
};

// What bounded searches did, summed over the searches (bench_scale's counters: where a
// query's time goes, and how far into the best-bin-first order its answer lies).
struct SearchCounts {
  size_t searches = 0;
  size_t leaves = 0;      // leaves whose rows were ranked
  size_t boxes = 0;       // node boxes a descent bounded the query against (two a level)
  size_t examined = 0;    // rows ranked by their codes
  size_t floats = 0;      // rows whose float distance was taken
  size_t completed = 0;   // rows examined when the result last changed
  size_t exact_ends = 0;  // searches the tree's bound ended (the others: the budget, or the map)
};

class PlaceIndex {
 public:
  explicit PlaceIndex(const std::vector<KeyframeDescriptor>& own, const IndexSearchPolicy& policy = {});
  ~PlaceIndex();
  PlaceIndex(PlaceIndex&&) noexcept;
  PlaceIndex& operator=(PlaceIndex&&) noexcept;

  size_t size() const;
  int dim() const;
  bool exact() const;  // whether knn is exact at this size
  // The k nearest own q to a query q, nearest first; `counts` (if given) adds what a
  // bounded search did.
  std::vector<Neighbor> knn(const std::vector<float>& q, int k, SearchCounts* counts = nullptr) const;
  // The same by scanning every q: the reference the approximate search is measured against.
  std::vector<Neighbor> knn_brute_force(const std::vector<float>& q, int k) const;
  // Bytes the index holds (q in the principal axes, their codes, the trees).
  size_t memory_bytes() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace frame
