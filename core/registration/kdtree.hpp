// A k-d tree over a Cloud (nanoflann), and the two queries registration needs:
// k nearest neighbours (covariances) and the nearest neighbour within a radius
// (correspondences). The radius bound prunes the search, which is most of GICP's time.
#pragma once

#include "core/common/types.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

namespace frame {

// nanoflann's view of a Cloud. The cloud must outlive the tree built on it.
struct CloudAdaptor {
  const Cloud* points = nullptr;
  size_t kdtree_get_point_count() const { return points->size(); }
  float kdtree_get_pt(size_t i, size_t dim) const { return (*points)[i][static_cast<int>(dim)]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};

using KdTreeIndex = nanoflann::KDTreeSingleIndexAdaptor<
    nanoflann::L2_Simple_Adaptor<float, CloudAdaptor, float, uint32_t>, CloudAdaptor, 3, uint32_t>;

// Neither copyable nor movable: nanoflann keeps a reference to the adaptor.
struct KdTree {
  explicit KdTree(const Cloud& points, size_t leaf_size = 12)
      : adaptor{&points}, index(3, adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(leaf_size)) {}
  KdTree(const KdTree&) = delete;
  KdTree& operator=(const KdTree&) = delete;

  CloudAdaptor adaptor;
  KdTreeIndex index;
};

// Result set keeping the single closest point closer than sqrt(max_sq_dist). Starting
// worstDist() at the radius lets nanoflann skip every branch farther than it.
struct NearestWithin {
  explicit NearestWithin(float max_sq_dist) : sq_dist(max_sq_dist) {}
  float worstDist() const { return sq_dist; }
  bool full() const { return found; }
  bool addPoint(float d, uint32_t i) {
    if (d < sq_dist) { sq_dist = d; index = i; found = true; }
    return true;
  }
  float sq_dist;
  uint32_t index = 0;
  bool found = false;
};

// Index of the closest point within sqrt(max_sq_dist) of q, or -1. sq_dist gets its distance.
inline int64_t nearest_within(const KdTree& tree, const Eigen::Vector3f& q, float max_sq_dist,
                              float* sq_dist) {
  NearestWithin result(max_sq_dist);
  tree.index.findNeighbors(result, q.data(), nanoflann::SearchParams(32, 0.0f, false));
  if (!result.found) return -1;
  *sq_dist = result.sq_dist;
  return result.index;
}

// Result set keeping the two closest points closer than sqrt(max_sq_dist): the nearest,
// chosen as NearestWithin chooses it, and the distance of the second, which bounds how far
// the query may move with the nearest staying the nearest.
struct NearestTwoWithin {
  explicit NearestTwoWithin(float max_sq_dist) : second_sq_dist(max_sq_dist) {}
  float worstDist() const { return second_sq_dist; }
  bool full() const { return found; }
  bool addPoint(float d, uint32_t i) {
    if (d < sq_dist || !found) {
      if (found) second_sq_dist = sq_dist;
      sq_dist = d, index = i, found = true;
    } else if (d < second_sq_dist) {
      second_sq_dist = d;
    }
    return true;
  }
  float sq_dist = std::numeric_limits<float>::infinity();
  float second_sq_dist;  // the second's, or max_sq_dist when there is none closer
  uint32_t index = 0;
  bool found = false;
};

// Index of the closest point within sqrt(max_sq_dist) of q, or -1, as nearest_within();
// sq_dist gets its distance and second_sq_dist the second closest's (max_sq_dist when no
// other point is closer than that).
inline int64_t nearest_two_within(const KdTree& tree, const Eigen::Vector3f& q, float max_sq_dist, float* sq_dist,
                                  float* second_sq_dist) {
  NearestTwoWithin result(max_sq_dist);
  tree.index.findNeighbors(result, q.data(), nanoflann::SearchParams(32, 0.0f, false));
  *second_sq_dist = result.second_sq_dist;
  if (!result.found) return -1;
  *sq_dist = result.sq_dist;
  return result.index;
}

// The k nearest points of q (the point itself included when it is in the tree).
// Returns how many were found (< k only for clouds smaller than k).
inline size_t knn(const KdTree& tree, const Eigen::Vector3f& q, size_t k, uint32_t* indices,
                  float* sq_dists) {
  return tree.index.knnSearch(q.data(), k, indices, sq_dists);
}

// The k nearest points of q when all k are known to lie closer than sqrt(bound_sq) (e.g. the
// k neighbours of a nearby point are all within that distance): the search prunes against
// the bound from its first leaf instead of against infinity until k points are found. Same
// answer as knn() when the bound holds; falls back to knn() when it did not (fewer found).
inline size_t knn_within(const KdTree& tree, const Eigen::Vector3f& q, size_t k, float bound_sq, uint32_t* indices,
                         float* sq_dists) {
  nanoflann::KNNResultSet<float, uint32_t> result(k);
  result.init(indices, sq_dists);
  if (k > 0) sq_dists[k - 1] = bound_sq;  // worstDist() until k are found
  tree.index.findNeighbors(result, q.data(), nanoflann::SearchParams(32, 0.0f, true));
  if (result.size() == k) return k;
  return knn(tree, q, k, indices, sq_dists);
}

// Result set collecting the index of every point closer than sqrt(max_sq_dist).
struct AllWithin {
  AllWithin(float max_sq_dist, std::vector<uint32_t>& out) : sq_dist(max_sq_dist), found(out) {}
  float worstDist() const { return sq_dist; }
  bool full() const { return true; }
  bool addPoint(float d, uint32_t i) {
    if (d < sq_dist) found.push_back(i);
    return true;
  }
  float sq_dist;
  std::vector<uint32_t>& found;
};

// Indices of every point within sqrt(max_sq_dist) of q, ascending.
inline std::vector<uint32_t> within_radius(const KdTree& tree, const Eigen::Vector3f& q, float max_sq_dist) {
  std::vector<uint32_t> out;
  AllWithin result(max_sq_dist, out);
  tree.index.findNeighbors(result, q.data(), nanoflann::SearchParams(32, 0.0f, false));
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace frame
