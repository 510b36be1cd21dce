#pragma once
// Order statistics of the benches' figures, one definition for every bench binary.

#include <algorithm>
#include <cmath>
#include <vector>

namespace frame::bench {

// The q-quantile of v by nearest rank: the smallest value with at least a fraction q of v at
// or under it (q = 0.5 of 20 values is the 10th). NAN when v is empty, so that a figure over
// nothing prints as nan rather than as a plausible 0.
inline double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double k = std::max(0.0, std::ceil(q * static_cast<double>(v.size())) - 1.0);
  return v[std::min(v.size() - 1, static_cast<size_t>(k))];
}

inline double median(std::vector<double> v) { return quantile(std::move(v), 0.5); }

}  // namespace frame::bench
