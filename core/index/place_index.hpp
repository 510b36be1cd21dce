// The egocentric place index: a k-d tree (nanoflann) over the robot's OWN q vectors.
#pragma once

#include "core/common/types.hpp"

#include <memory>
#include <vector>

namespace frame {

struct Neighbor {
  int index = -1;      // into the vectors the index was built from
  float distance = 0;  // Euclidean
};

class PlaceIndex {
 public:
  explicit PlaceIndex(const std::vector<KeyframeDescriptor>& own);
  ~PlaceIndex();
  PlaceIndex(PlaceIndex&&) noexcept;
  PlaceIndex& operator=(PlaceIndex&&) noexcept;

  size_t size() const;
  int dim() const;
  // The k nearest own q to a query q, nearest first.
  std::vector<Neighbor> knn(const std::vector<float>& q, int k) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace frame
