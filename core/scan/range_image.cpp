#include "core/scan/range_image.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace frame {

Eigen::Matrix3f leveling_rotation(const Pose& T_map_sensor) {
  const Pose L = leveled_frame(T_map_sensor);
  return (L.linear().transpose() * T_map_sensor.linear()).cast<float>();
}

float fast_atan2(float y, float x) {
  const float ax = std::abs(x), ay = std::abs(y);
  const float mx = std::max(ax, ay);
  if (mx == 0.0f) return 0.0f;
  const float a = std::min(ax, ay) / mx;
  const float s = a * a;
  // Minimax polynomial for atan on [0, 1].
  float r = ((((0.0208351f * s - 0.085133f) * s + 0.180141f) * s - 0.3302995f) * s + 0.999866f) * a;
  if (ay > ax) r = 1.57079637f - r;
  if (x < 0.0f) r = 3.14159274f - r;
  return y < 0.0f ? -r : r;
}

namespace {

// The projection's constants, shared by both kernels so that they compute the same floats.
struct Band {
  float tan_lo, tan_hi, tan_lo2, tan_hi2;
  float row_scale, sector_scale;
  float min_r2, max_r2;
  Eigen::Matrix3f R;
  int rows, sectors;
};

// A cell keeps its nearest point, the first of equal ones: points arrive in scan order.
inline void keep_nearest(RangeImage& img, const Band& band, int row_raw, int sector_raw, float rho, float z) {
  const int row = std::clamp(row_raw, 0, band.rows - 1);
  const int sector = std::min(band.sectors - 1, sector_raw);
  const size_t cell = static_cast<size_t>(row) * band.sectors + sector;
  if (img.rho[cell] == 0.0f || rho < img.rho[cell]) {
    img.rho[cell] = rho;
    img.z[cell] = z;
  }
}

// One point. A point with a non-finite coordinate has a NaN or infinite r2, which the range
// test refuses: it never reaches a cell.
inline void project_point(RangeImage& img, const Band& band, const Eigen::Vector3f& p) {
  const float r2 = p.squaredNorm();
  if (!(r2 >= band.min_r2 && r2 <= band.max_r2)) return;
  const float z = band.R.row(2) * p;
  const float rho2 = r2 - z * z;  // rotation keeps the norm
  // tan(elevation) = z / rho in [tan_lo, tan_hi], tested without a square root first.
  if ((z < 0.0f && z * z > band.tan_lo2 * rho2) || (z > 0.0f && z * z > band.tan_hi2 * rho2)) return;
  const float rho = std::sqrt(rho2);
  const float t = z / rho;
  if (t < band.tan_lo || t > band.tan_hi) return;
  const float x = band.R.row(0) * p;
  const float y = band.R.row(1) * p;
  float az = fast_atan2(y, x);
  if (az < 0.0f) az += 6.28318531f;
  keep_nearest(img, band, static_cast<int>((t - band.tan_lo) * band.row_scale), static_cast<int>(az * band.sector_scale),
               rho, z);
}

#if defined(__SSE2__)
// Four points at a time, without a branch until the cell update: whether a point is in the
// band is close to a coin toss on a tilted or sparse sensor, and the scalar kernel's
// branches mispredicted on about every other point. Every lane computes the scalar kernel's
// floats in its order (Eigen sums a 3-vector dot product as a0 b0 + (a1 b1 + a2 b2)), with
// the same IEEE operations, so the image is the same to the bit.
inline __m128 select(__m128 mask, __m128 a, __m128 b) { return _mm_or_ps(_mm_and_ps(mask, a), _mm_andnot_ps(mask, b)); }

inline __m128 dot(const Eigen::Matrix3f& R, int row, __m128 x, __m128 y, __m128 z) {
  const __m128 yz = _mm_add_ps(_mm_mul_ps(_mm_set1_ps(R(row, 1)), y), _mm_mul_ps(_mm_set1_ps(R(row, 2)), z));
  return _mm_add_ps(_mm_mul_ps(_mm_set1_ps(R(row, 0)), x), yz);
}

// fast_atan2 on four lanes, operation for operation.
inline __m128 fast_atan2_4(__m128 y, __m128 x) {
  const __m128 sign = _mm_set1_ps(-0.0f), zero = _mm_setzero_ps();
  const __m128 ax = _mm_andnot_ps(sign, x), ay = _mm_andnot_ps(sign, y);
  const __m128 mx = _mm_max_ps(ax, ay), mn = _mm_min_ps(ax, ay);  // equal lanes: either is the same value
  const __m128 a = _mm_div_ps(mn, mx);
  const __m128 s = _mm_mul_ps(a, a);
  __m128 r = _mm_sub_ps(_mm_mul_ps(_mm_set1_ps(0.0208351f), s), _mm_set1_ps(0.085133f));
  r = _mm_add_ps(_mm_mul_ps(r, s), _mm_set1_ps(0.180141f));
  r = _mm_sub_ps(_mm_mul_ps(r, s), _mm_set1_ps(0.3302995f));
  r = _mm_add_ps(_mm_mul_ps(r, s), _mm_set1_ps(0.999866f));
  r = _mm_mul_ps(r, a);
  r = select(_mm_cmpgt_ps(ay, ax), _mm_sub_ps(_mm_set1_ps(1.57079637f), r), r);
  r = select(_mm_cmplt_ps(x, zero), _mm_sub_ps(_mm_set1_ps(3.14159274f), r), r);
  r = _mm_xor_ps(r, _mm_and_ps(_mm_cmplt_ps(y, zero), sign));
  return _mm_andnot_ps(_mm_cmpeq_ps(mx, zero), r);
}

// The points of the band, in scan order, as the update pass takes them.
struct BandHits {
  static constexpr size_t kPoints = 512;  // points projected a pass: the hits stay in L1
  alignas(16) uint32_t cell[kPoints + 4];  // + one vector of lanes written past the last hit
  alignas(16) float rho[kPoints + 4];
  alignas(16) float z[kPoints + 4];
};

// Points [0, n - n % 4) of `points`; returns how many it projected. A first pass computes
// four points at a time and appends those in the band to `hits` without a branch (a lane's
// values are always written, the count grows by whether it is in); the second updates the
// cells from them in order.
size_t project_points_sse2(RangeImage& img, const Band& band, const Eigen::Vector3f* points, size_t n) {
  static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float), "points are packed x y z");
  const float* f = points->data();
  const __m128 min_r2 = _mm_set1_ps(band.min_r2), max_r2 = _mm_set1_ps(band.max_r2);
  const __m128 tan_lo = _mm_set1_ps(band.tan_lo), tan_hi = _mm_set1_ps(band.tan_hi);
  const __m128 tan_lo2 = _mm_set1_ps(band.tan_lo2), tan_hi2 = _mm_set1_ps(band.tan_hi2);
  const __m128 row_scale = _mm_set1_ps(band.row_scale), sector_scale = _mm_set1_ps(band.sector_scale);
  // Row and sector are clamped before they are truncated: both are >= 0 in the band, where
  // trunc(min(v, last)) = min(trunc(v), last) for an integer `last`, as the scalar kernel has it.
  const __m128 last_row = _mm_set1_ps(static_cast<float>(band.rows - 1));
  const __m128 last_sector = _mm_set1_ps(static_cast<float>(band.sectors - 1));
  const __m128 zero = _mm_setzero_ps(), two_pi = _mm_set1_ps(6.28318531f);
  const uint32_t sectors = static_cast<uint32_t>(band.sectors);
  alignas(16) int32_t row_l[4], sector_l[4];
  BandHits hits;
  const size_t whole = n - n % 4;
  for (size_t first = 0; first < whole; first += BandHits::kPoints) {
    const size_t end = std::min(whole, first + BandHits::kPoints);
    size_t m = 0;
    for (size_t i = first; i < end; i += 4) {
      // x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3 -> x, y, z of the four points.
      const float* q = f + 3 * i;
      const __m128 a = _mm_loadu_ps(q), b = _mm_loadu_ps(q + 4), c = _mm_loadu_ps(q + 8);
      const __m128 px = _mm_shuffle_ps(_mm_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 3, 0)),
                                       _mm_shuffle_ps(b, c, _MM_SHUFFLE(1, 1, 2, 2)), _MM_SHUFFLE(2, 0, 1, 0));
      const __m128 py = _mm_shuffle_ps(_mm_shuffle_ps(a, b, _MM_SHUFFLE(3, 0, 1, 1)),
                                       _mm_shuffle_ps(b, c, _MM_SHUFFLE(2, 2, 3, 3)), _MM_SHUFFLE(2, 0, 2, 0));
      const __m128 pz = _mm_shuffle_ps(_mm_shuffle_ps(a, b, _MM_SHUFFLE(1, 1, 2, 2)),
                                       _mm_shuffle_ps(c, c, _MM_SHUFFLE(3, 3, 0, 0)), _MM_SHUFFLE(2, 0, 2, 0));
      const __m128 r2 = _mm_add_ps(_mm_mul_ps(px, px), _mm_add_ps(_mm_mul_ps(py, py), _mm_mul_ps(pz, pz)));
      const __m128 z = dot(band.R, 2, px, py, pz);
      const __m128 zz = _mm_mul_ps(z, z);
      const __m128 rho2 = _mm_sub_ps(r2, zz);
      const __m128 in_range = _mm_and_ps(_mm_cmpge_ps(r2, min_r2), _mm_cmple_ps(r2, max_r2));
      const __m128 below = _mm_and_ps(_mm_cmplt_ps(z, zero), _mm_cmpgt_ps(zz, _mm_mul_ps(tan_lo2, rho2)));
      const __m128 above = _mm_and_ps(_mm_cmpgt_ps(z, zero), _mm_cmpgt_ps(zz, _mm_mul_ps(tan_hi2, rho2)));
      const __m128 rho = _mm_sqrt_ps(rho2);  // NaN where rho2 < 0: those lanes are `below` or `above`
      const __m128 t = _mm_div_ps(z, rho);
      const __m128 in_band = _mm_and_ps(_mm_cmpge_ps(t, tan_lo), _mm_cmple_ps(t, tan_hi));
      const int keep = _mm_movemask_ps(_mm_andnot_ps(_mm_or_ps(below, above), _mm_and_ps(in_range, in_band)));
      const __m128 x = dot(band.R, 0, px, py, pz), y = dot(band.R, 1, px, py, pz);
      __m128 az = fast_atan2_4(y, x);
      az = _mm_add_ps(az, _mm_and_ps(_mm_cmplt_ps(az, zero), two_pi));
      const __m128 row = _mm_min_ps(_mm_mul_ps(_mm_sub_ps(t, tan_lo), row_scale), last_row);
      _mm_store_si128(reinterpret_cast<__m128i*>(row_l), _mm_cvttps_epi32(row));
      _mm_store_si128(reinterpret_cast<__m128i*>(sector_l), _mm_cvttps_epi32(_mm_min_ps(_mm_mul_ps(az, sector_scale), last_sector)));
      alignas(16) float rho_l[4], z_l[4];
      _mm_store_ps(rho_l, rho);
      _mm_store_ps(z_l, z);
      for (int k = 0; k < 4; ++k) {
        hits.cell[m] = static_cast<uint32_t>(row_l[k]) * sectors + static_cast<uint32_t>(sector_l[k]);
        hits.rho[m] = rho_l[k];
        hits.z[m] = z_l[k];
        m += static_cast<size_t>((keep >> k) & 1);
      }
    }
    for (size_t j = 0; j < m; ++j) {
      const uint32_t cell = hits.cell[j];
      if (img.rho[cell] == 0.0f || hits.rho[j] < img.rho[cell]) {
        img.rho[cell] = hits.rho[j];
        img.z[cell] = hits.z[j];
      }
    }
  }
  return whole;
}
#endif

}  // namespace

RangeImage blank_range_image(const RangeImageConfig& config) {
  RangeImage img;
  img.sectors = config.sectors;
  img.rows = config.rows;
  img.rho.assign(static_cast<size_t>(img.sectors) * img.rows, 0.0f);
  img.z.assign(img.rho.size(), 0.0f);
  return img;
}

RangeImage project_band(const Cloud& scan, const Eigen::Matrix3f& R_level, const RangeImageConfig& config) {
  RangeImage img = blank_range_image(config);

  Band band;
  band.tan_lo = static_cast<float>(std::tan(config.band_low_deg * M_PI / 180.0));
  band.tan_hi = static_cast<float>(std::tan(config.band_high_deg * M_PI / 180.0));
  band.tan_lo2 = band.tan_lo * band.tan_lo;
  band.tan_hi2 = band.tan_hi * band.tan_hi;
  band.row_scale = static_cast<float>(img.rows) / (band.tan_hi - band.tan_lo);
  band.sector_scale = static_cast<float>(img.sectors / (2.0 * M_PI));
  band.min_r2 = static_cast<float>(config.min_range_m * config.min_range_m);
  band.max_r2 = static_cast<float>(config.max_range_m * config.max_range_m);
  band.R = R_level;
  band.rows = img.rows;
  band.sectors = img.sectors;

  size_t done = 0;
#if defined(__SSE2__)
  done = project_points_sse2(img, band, scan.data(), scan.size());
#endif
  for (size_t i = done; i < scan.size(); ++i) project_point(img, band, scan[i]);
  return img;
}

namespace {

constexpr float kFlatSlope = 0.15f;   // |dz| / |d rho|
constexpr float kFlatMinDrho = 0.3f;  // m: closer cells are range noise, not a surface
constexpr float kWallSlope = 0.3f;    // |d rho| / |dz|
constexpr float kWallMinDz = 0.05f;   // m
constexpr float kWallNoise = 0.05f;   // m: range noise allowed on a wall

}  // namespace

RangeImage drop_floor_and_ceiling(RangeImage img) {
  std::vector<char> wall(img.rho.size(), 0), flat(img.rho.size(), 0);
  for (int s = 0; s < img.sectors; ++s)
    for (int a = 0; a < img.rows; ++a) {
      const float ra = img.at(a, s);
      if (ra <= 0.0f) continue;
      const size_t ia = static_cast<size_t>(a) * img.sectors + s;
      for (int b = a + 1; b < img.rows; ++b) {
        const float rb = img.at(b, s);
        if (rb <= 0.0f) continue;
        const size_t ib = static_cast<size_t>(b) * img.sectors + s;
        const float dz = std::abs(img.z[ib] - img.z[ia]), dr = std::abs(rb - ra);
        if (dz >= kWallMinDz && dr <= kWallSlope * dz + kWallNoise) wall[ia] = wall[ib] = 1;
        if (dr >= kFlatMinDrho && dz <= kFlatSlope * dr) flat[ia] = flat[ib] = 1;
      }
    }
  for (size_t i = 0; i < img.rho.size(); ++i)
    if (flat[i] && !wall[i]) img.rho[i] = 0.0f;
  return img;
}

}  // namespace frame
