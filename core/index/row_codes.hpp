// Rows of q as one signed byte a coordinate, and the squared-distance kernels the place
// index ranks with.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace frame::index_detail {

// Coordinates a kernel step: codes and query are padded to a multiple of it (with zero
// scale and zero query, so the padding adds nothing to a distance).
constexpr size_t kLanes = 16;

inline size_t padded(size_t dim) { return (dim + kLanes - 1) / kLanes * kLanes; }

#if defined(__SSE2__)
inline float horizontal_sum(__m128 v) {
  const __m128 s = _mm_add_ps(v, _mm_movehl_ps(v, v));
  return _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps(s, s, 1)));
}

// 16 signed bytes to four vectors of four floats.
inline void widen(const int8_t* p, __m128 out[4]) {
  const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  const __m128i lo = _mm_srai_epi16(_mm_unpacklo_epi8(b, b), 8), hi = _mm_srai_epi16(_mm_unpackhi_epi8(b, b), 8);
  out[0] = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpacklo_epi16(lo, lo), 16));
  out[1] = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpackhi_epi16(lo, lo), 16));
  out[2] = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpacklo_epi16(hi, hi), 16));
  out[3] = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpackhi_epi16(hi, hi), 16));
}
#endif

// Squared distance of two rows of `dim` floats, abandoned once past `limit` (checked every
// kLanes coordinates). Four independent sums: one running sum is a chain of dependent
// additions, which took longer than the row's memory traffic.
inline float distance2(const float* a, const float* b, size_t dim, float limit) {
  size_t i = 0;
  float d2 = 0;
#if defined(__SSE2__)
  __m128 acc[4] = {_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()};
  for (; i + kLanes <= dim; i += kLanes) {
    for (int j = 0; j < 4; ++j) {
      const __m128 v = _mm_sub_ps(_mm_loadu_ps(a + i + 4 * j), _mm_loadu_ps(b + i + 4 * j));
      acc[j] = _mm_add_ps(acc[j], _mm_mul_ps(v, v));
    }
    d2 = horizontal_sum(_mm_add_ps(_mm_add_ps(acc[0], acc[1]), _mm_add_ps(acc[2], acc[3])));
    if (d2 > limit) return d2;
  }
#endif
  for (; i < dim; ++i) d2 += (a[i] - b[i]) * (a[i] - b[i]);
  return d2;
}

// q rows (already in the index's principal axes) as codes: a row is one cache line
// instead of four, so a query's scan over ~1k rows scattered through the index reads a
// quarter of the bytes and converts them with a quarter of the loads. Each axis has its
// own scale: the principal axes' spreads differ by orders of magnitude.
struct RowCodes {
  // Codes span +-126: the tree's boxes are rounded one code outwards and still fit a byte.
  static constexpr float kMaxCode = 126.0f;
  size_t dim = 0, width = 0;    // coordinates, and coordinates a stored row (padded)
  std::vector<float> scale;     // width: float a code unit (0 in the padding)
  std::vector<int8_t> codes;    // row x width
  std::vector<float> error;     // row -> |q - decoded code|, a little over

  // Scales from the rows' extent on each axis.
  void fit(const std::vector<float>& Q, size_t d) {
    dim = d, width = padded(d);
    scale.assign(width, 0.0f);
    const size_t n = Q.size() / d;
    for (size_t r = 0; r < n; ++r)
      for (size_t a = 0; a < d; ++a) scale[a] = std::max(scale[a], std::abs(Q[r * d + a]));
    for (size_t a = 0; a < d; ++a) scale[a] = scale[a] > 0 ? scale[a] / kMaxCode : 1.0f;  // an all-0 axis codes 0 exactly
  }

  void encode(const std::vector<float>& Q) {
    const size_t n = Q.size() / dim;
    codes.assign(n * width, 0);
    error.resize(n);
    std::vector<float> inverse(dim);
    for (size_t a = 0; a < dim; ++a) inverse[a] = 1.0f / scale[a];
    for (size_t r = 0; r < n; ++r) {
      float e2 = 0;
      for (size_t a = 0; a < dim; ++a) {
        // Rounded to nearest by hand: nearbyint is a library call without SSE4.1, and the
        // build codes every coordinate of the map.
        const float x = std::clamp(Q[r * dim + a] * inverse[a], -kMaxCode, kMaxCode);
        const auto c = static_cast<int>(x + (x >= 0 ? 0.5f : -0.5f));
        codes[r * width + a] = static_cast<int8_t>(c);
        const float e = Q[r * dim + a] - static_cast<float>(c) * scale[a];
        e2 += e * e;
      }
      // Rounded up: the error bounds a distance from below, float rounding must not make
      // it claim more than it knows.
      error[r] = std::sqrt(e2) * 1.001f + 1e-6f;
    }
  }

  // Squared distance from r (rotated q, padded to `width` with zeros) to a row's decoded
  // code, abandoned once past `limit`.
  float distance2(const float* r, size_t row, float limit) const {
    const int8_t* c = &codes[row * width];
    float d2 = 0;
#if defined(__SSE2__)
    __m128 acc[4] = {_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps()};
    for (size_t i = 0; i < width; i += kLanes) {
      __m128 x[4];
      widen(c + i, x);
      for (int j = 0; j < 4; ++j) {
        const __m128 v = _mm_sub_ps(_mm_mul_ps(x[j], _mm_loadu_ps(&scale[i + 4 * j])), _mm_loadu_ps(r + i + 4 * j));
        acc[j] = _mm_add_ps(acc[j], _mm_mul_ps(v, v));
      }
      d2 = horizontal_sum(_mm_add_ps(_mm_add_ps(acc[0], acc[1]), _mm_add_ps(acc[2], acc[3])));
      if (d2 > limit) return d2;
    }
#else
    for (size_t i = 0; i < width; ++i) {
      const float v = static_cast<float>(c[i]) * scale[i] - r[i];
      d2 += v * v;
    }
#endif
    return d2;
  }
};

}  // namespace frame::index_detail
