#include "core/descriptor/pair_distances.hpp"

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace frame {

namespace {
constexpr int kEdges = kPairDistanceBins + 1;
}  // namespace

// The pairs are not binned one by one (a search a pair, and an increment that depends on
// the last one when neighbouring pairs fall in one bin): for every edge k, reached[k] counts
// the pairs with edges2[k] <= d2, and bin b holds reached[b] - reached[b + 1]. The counts,
// hence the histogram, are those of binning each pair; d2 is computed as Eigen's
// (p_i - p_j).squaredNorm() does, dx dx + dy dy.
std::array<uint64_t, kPairDistanceBins> pair_distance_histogram(const std::vector<Eigen::Vector2f>& points,
                                                                const std::array<float, kPairDistanceBins + 1>& edges2) {
  const size_t n = points.size();
  std::vector<float> xs(n), ys(n);
  for (size_t i = 0; i < n; ++i) xs[i] = points[i].x(), ys[i] = points[i].y();
  std::array<uint64_t, kEdges> reached{};
  for (size_t i = 0; i + 1 < n; ++i) {
    const float xi = xs[i], yi = ys[i];
    size_t j = i + 1;
#if defined(__SSE2__)
    // Four pairs at a time, counted per point i (a lane counts at most n / 4 pairs).
    __m128i lanes[kEdges];
    for (auto& l : lanes) l = _mm_setzero_si128();
    const __m128 vxi = _mm_set1_ps(xi), vyi = _mm_set1_ps(yi);
    for (; j + 4 <= n; j += 4) {
      const __m128 dx = _mm_sub_ps(vxi, _mm_loadu_ps(&xs[j])), dy = _mm_sub_ps(vyi, _mm_loadu_ps(&ys[j]));
      const __m128 d2 = _mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy));
      for (int k = 0; k < kEdges; ++k)  // all ones (-1) where edges2[k] <= d2
        lanes[k] = _mm_sub_epi32(lanes[k], _mm_castps_si128(_mm_cmple_ps(_mm_set1_ps(edges2[k]), d2)));
    }
    for (int k = 0; k < kEdges; ++k) {
      alignas(16) uint32_t c[4];
      _mm_store_si128(reinterpret_cast<__m128i*>(c), lanes[k]);
      reached[k] += uint64_t{c[0]} + c[1] + c[2] + c[3];
    }
#endif
    for (; j < n; ++j) {
      const float dx = xi - xs[j], dy = yi - ys[j];
      const float d2 = dx * dx + dy * dy;
      for (int k = 0; k < kEdges; ++k) reached[k] += edges2[k] <= d2 ? 1 : 0;
    }
  }
  std::array<uint64_t, kPairDistanceBins> counts{};
  for (int b = 0; b < kPairDistanceBins; ++b) counts[b] = reached[b] - reached[b + 1];
  return counts;
}

}  // namespace frame
