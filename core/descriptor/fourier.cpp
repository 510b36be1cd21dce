// The handcrafted "fourier" backend.
//
// From the levelled band range image (core/scan/range_image.hpp), without its floor and
// ceiling returns, two azimuth profiles:
//   near[s] = proximity of the nearest horizontal distance in sector s (the wall profile)
//   mid[s]  = proximity of the median over the sector's occupied elevation cells
// Both are statistics over cells, not over points: they do not depend on the beam count or
// the point density, and the near-horizontal band is seen by every sensor once levelled.
//
// w = [near | mid] (2 x sectors floats): orientation-specific. The yaw is the circular
//     shift that maximises their normalised circular cross-correlation, refined by a
//     parabola through the peak.
// q = 64 rotation-invariant numbers (a rotation about z is a circular shift of the
//     columns, which none of them sees):
//     [ 0, 16) quantiles of the near profile     (how far the walls are)
//     [16, 32) quantiles of the mid profile      (the same over the whole band)
//     [32, 48) occupancy of 16 log-spaced range rings (Scan Context's ring key)
//     [48, 64) D2 shape distribution of the wall outline (what the place looks like from
//              anywhere in it: robust to the 2-5 m between two robots' paths)
//     Block weights were chosen on balm (tests/test_descriptor_balm.cpp) and synthetic
//     scenes (tests/test_descriptor_synthetic.cpp).
#include "core/descriptor/descriptor.hpp"
#include "core/descriptor/pair_distances.hpp"
#include "core/scan/range_image.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

namespace frame {
namespace {

constexpr int kQuantiles = 16;  // per profile
constexpr int kRings = 16;      // occupancy of log-spaced range rings
constexpr int kD2Bins = kPairDistanceBins;  // log-spaced outline distances in [kD2Min, kD2Max)
constexpr int kQSize = 2 * kQuantiles + kRings + kD2Bins;  // 64

constexpr float kWNear = 0.5f;
constexpr float kWMid = 1.0f;
constexpr float kWRing = 1.5f;
constexpr float kWD2 = 4.0f;

constexpr float kProximityScale = 5.0f;  // m
constexpr float kD2Min = 1.0f, kD2Max = 40.0f;  // m
constexpr float kD2Step = 0.5f;                  // m between outline samples
constexpr size_t kD2MaxPoints = 400;             // bounds the pair count (time)

// Range -> profile value: proximity r0 / (r0 + rho), in (0, 1]. It compresses far ranges,
// where a sparse sensor most often misses what a dense one sees (a far sector that one sees
// empty and the other at 25 m differ by 0.1, not by log(60 / 25) = 0.9), and it keeps the
// resolution of the near walls that locate a place.
float proximity(float rho) { return kProximityScale / (kProximityScale + rho); }

struct Profiles {
  std::vector<float> near_rho;  // m; max range where the sector is empty
  std::vector<float> near;
  std::vector<float> mid;
};

Profiles sector_profiles(const RangeImage& img, float max_range) {
  Profiles p;
  p.near_rho.assign(img.sectors, max_range);
  p.near.assign(img.sectors, proximity(max_range));
  p.mid.assign(img.sectors, proximity(max_range));
  std::vector<float> cells;
  cells.reserve(img.rows);
  for (int s = 0; s < img.sectors; ++s) {
    cells.clear();
    for (int r = 0; r < img.rows; ++r)
      if (const float v = img.at(r, s); v > 0.0f) cells.push_back(v);
    // An empty sector looks out into the open: it reads as max range.
    if (cells.empty()) continue;
    const auto mid = cells.begin() + cells.size() / 2;
    std::nth_element(cells.begin(), mid, cells.end());
    p.mid[s] = proximity(*mid);
    p.near_rho[s] = *std::min_element(cells.begin(), cells.end());
    p.near[s] = proximity(p.near_rho[s]);
  }
  return p;
}

// Values of v at fractions (i + 0.5) / n of its sorted order: invariant to any permutation
// of the sectors, hence to rotation, and only slowly varying with translation.
void append_quantiles(std::vector<float> v, int n, float weight, std::vector<float>& q) {
  std::sort(v.begin(), v.end());
  for (int i = 0; i < n; ++i) {
    const size_t k = std::min(v.size() - 1, static_cast<size_t>((i + 0.5) * v.size() / n));
    q.push_back(weight * v[k]);
  }
}

// Fraction of sectors that have a return in each log-spaced ring [r_j, r_j+1): a polar
// occupancy that ignores azimuth (Scan Context's ring key, on the levelled band).
void append_rings(const RangeImage& img, float min_range, float max_range, int n, float weight,
                  std::vector<float>& q) {
  std::vector<int> hits(n, 0);
  std::vector<char> seen(n);
  const float lmin = std::log(min_range), scale = n / (std::log(max_range) - lmin);
  for (int s = 0; s < img.sectors; ++s) {
    std::fill(seen.begin(), seen.end(), 0);
    for (int r = 0; r < img.rows; ++r) {
      const float v = img.at(r, s);
      if (v <= 0.0f) continue;
      const int j = std::clamp(static_cast<int>((std::log(v) - lmin) * scale), 0, n - 1);
      if (!seen[j]) ++hits[j];
      seen[j] = 1;
    }
  }
  for (int j = 0; j < n; ++j) q.push_back(weight * static_cast<float>(hits[j]) / img.sectors);
}

// The wall outline: the near profile's points, joined between consecutive sectors that are
// both returns without a depth jump, and resampled evenly along its length.
std::vector<Eigen::Vector2f> outline_points(const std::vector<float>& rho, float max_range) {
  const int S = static_cast<int>(rho.size());
  auto at = [&](int s) {
    const float a = (s + 0.5f) * 6.28318531f / S;
    return Eigen::Vector2f(rho[s] * std::cos(a), rho[s] * std::sin(a));
  };
  auto joined = [&](int s) {
    const float r0 = rho[s], r1 = rho[(s + 1) % S];
    return r0 < max_range && r1 < max_range && std::max(r0, r1) < 1.5f * std::min(r0, r1);
  };
  float length = 0.0f;
  for (int s = 0; s < S; ++s)
    if (joined(s)) length += (at((s + 1) % S) - at(s)).norm();
  // Long outlines (outdoors) are sampled more coarsely: the pair count stays bounded.
  const float step = std::max(kD2Step, length / kD2MaxPoints);
  std::vector<Eigen::Vector2f> pts;
  for (int s = 0; s < S; ++s) {
    if (rho[s] >= max_range) continue;
    const Eigen::Vector2f a = at(s);
    pts.push_back(a);
    if (!joined(s)) continue;
    const Eigen::Vector2f b = at((s + 1) % S);
    const int k = static_cast<int>((b - a).norm() / step);
    for (int i = 1; i <= k; ++i) pts.push_back(a + (b - a) * (static_cast<float>(i) / (k + 1)));
  }
  return pts;
}

// Shape distribution (D2) of the wall outline: the histogram of the distances between its
// points. Sampling evenly along the outline, not in angle, makes it depend on the visible
// geometry rather than on where the sensor stands in it: keyframes a few metres apart in
// one room or corridor see nearly the same outline, hence nearly the same histogram.
void append_d2(const std::vector<float>& rho, float max_range, float weight, std::vector<float>& q) {
  const std::vector<Eigen::Vector2f> pts = outline_points(rho, max_range);
  // Squared bin edges: no logarithm in the pair loop.
  std::array<float, kD2Bins + 1> edges2;
  for (int b = 0; b <= kD2Bins; ++b) {
    const float e = kD2Min * std::pow(kD2Max / kD2Min, static_cast<float>(b) / kD2Bins);
    edges2[b] = e * e;
  }
  const std::array<uint64_t, kD2Bins> h = pair_distance_histogram(pts, edges2);
  uint64_t total = 0;
  for (const uint64_t c : h) total += c;
  for (int b = 0; b < kD2Bins; ++b) q.push_back(weight * static_cast<float>(total > 0 ? static_cast<double>(h[b]) / static_cast<double>(total) : 0.0));
}

class FourierBackend final : public DescriptorBackend {
 public:
  explicit FourierBackend(const DescriptorConfig& c) : config_(c) {
    if (c.sectors < 16 || 2 * c.sectors * sizeof(float) > 1024)
      throw std::invalid_argument("fourier descriptor: sectors must be in [16, 128] (w <= 1 KB)");
    if (c.rows < 1 || c.band_deg <= 0.0 || c.max_range_m <= c.min_range_m || c.min_range_m <= 0.0)
      throw std::invalid_argument("fourier descriptor: bad rows, band or range");
    image_.sectors = c.sectors;
    image_.rows = c.rows;
    image_.band_low_deg = std::max(-c.band_deg, c.band_floor_deg);
    image_.band_high_deg = c.band_deg;
    image_.min_range_m = c.min_range_m;
    image_.max_range_m = c.max_range_m;
  }

  std::string name() const override { return "fourier"; }
  int q_size() const override { return kQSize; }
  int w_size() const override { return 2 * config_.sectors; }

  Descriptor compute(const Cloud& scan, const Pose& T_map_sensor, const SensorInfo&) const override {
    const RangeImage img = drop_floor_and_ceiling(project_band(scan, leveling_rotation(T_map_sensor), image_));
    const auto max_r = static_cast<float>(config_.max_range_m);
    const Profiles p = sector_profiles(img, max_r);
    Descriptor d;
    d.q.reserve(kQSize);
    append_quantiles(p.near, kQuantiles, kWNear, d.q);
    append_quantiles(p.mid, kQuantiles, kWMid, d.q);
    append_rings(img, static_cast<float>(config_.min_range_m), max_r, kRings, kWRing, d.q);
    append_d2(p.near_rho, max_r, kWD2, d.q);
    d.w.reserve(2 * img.sectors);
    d.w = p.near;
    d.w.insert(d.w.end(), p.mid.begin(), p.mid.end());
    return d;
  }

  YawEstimate estimate_yaw(const Descriptor& own, const Descriptor& peer) const override;
  std::vector<YawEstimate> estimate_yaws(const Descriptor& own, const Descriptor& peer, int max_peaks) const override;

 private:
  DescriptorConfig config_;
  RangeImageConfig image_;
};

// One channel of w, zero-mean and unit-norm (all zero when the channel is flat).
std::vector<double> normalised(const std::vector<float>& w, int channel, int n) {
  std::vector<double> v(w.begin() + channel * n, w.begin() + (channel + 1) * n);
  double mean = 0.0;
  for (double x : v) mean += x;
  mean /= n;
  double ss = 0.0;
  for (double& x : v) {
    x -= mean;
    ss += x * x;
  }
  const double inv = ss > 1e-18 ? 1.0 / std::sqrt(ss) : 0.0;
  for (double& x : v) x *= inv;
  return v;
}

// Normalised circular cross-correlation, averaged over the channels of w:
// c(s) = sum_i own[i] * peer[i - s]. own[i] ~ peer[i - s] means a feature at peer azimuth
// phi is at phi + s * bin in own, i.e. dtheta = s * bin. Direct O(n^2): n = 120 is cheaper
// than an FFT's set-up, and the yaw is estimated only for a few candidate pairs.
std::vector<double> correlation(const std::vector<float>& own_w, const std::vector<float>& peer_w, int n) {
  std::vector<double> c(n, 0.0);
  for (int ch = 0; ch < 2; ++ch) {
    const std::vector<double> a = normalised(own_w, ch, n), b = normalised(peer_w, ch, n);
    for (int s = 0; s < n; ++s) {
      double sum = 0.0;
      for (int i = 0; i < n; ++i) sum += a[i] * b[(i - s + n) % n];
      c[s] += 0.5 * sum;
    }
  }
  return c;
}

// The yaw at correlation peak `best`, refined by a parabola through it and its neighbours.
YawEstimate refine_peak(const std::vector<double>& c, int best) {
  const int n = static_cast<int>(c.size());
  const double cm = c[(best - 1 + n) % n], c0 = c[best], cp = c[(best + 1) % n];
  const double den = cm - 2.0 * c0 + cp;
  const double frac = den < 0.0 ? std::clamp(0.5 * (cm - cp) / den, -0.5, 0.5) : 0.0;
  YawEstimate est;
  est.yaw_rad = std::remainder((best + frac) * 2.0 * M_PI / n, 2.0 * M_PI);
  est.score = std::clamp(c0, 0.0, 1.0);
  return est;
}

YawEstimate FourierBackend::estimate_yaw(const Descriptor& own, const Descriptor& peer) const {
  const auto yaws = estimate_yaws(own, peer, 1);
  return yaws.empty() ? YawEstimate{} : yaws.front();
}

std::vector<YawEstimate> FourierBackend::estimate_yaws(const Descriptor& own, const Descriptor& peer,
                                                       int max_peaks) const {
  const int n = config_.sectors;
  if (own.w.size() != static_cast<size_t>(2 * n) || peer.w.size() != own.w.size()) return {YawEstimate{}};
  const std::vector<double> c = correlation(own.w, peer.w, n);
  // Local maxima, best first, at least 30 deg from any better one.
  std::vector<int> peaks;
  for (int s = 0; s < n; ++s)
    if (c[s] >= c[(s - 1 + n) % n] && c[s] > c[(s + 1) % n]) peaks.push_back(s);
  std::sort(peaks.begin(), peaks.end(), [&](int a, int b) { return c[a] > c[b]; });
  const int min_sep = std::max(1, n / 12);
  std::vector<YawEstimate> out;
  std::vector<int> kept;
  for (int p : peaks) {
    if (static_cast<int>(out.size()) >= std::max(1, max_peaks)) break;
    const bool near = std::any_of(kept.begin(), kept.end(), [&](int k) {
      const int d = std::abs(p - k);
      return std::min(d, n - d) < min_sep;
    });
    if (near) continue;
    kept.push_back(p);
    out.push_back(refine_peak(c, p));
  }
  if (out.empty()) out.push_back(refine_peak(c, 0));
  return out;
}

}  // namespace

std::unique_ptr<DescriptorBackend> make_descriptor_backend(const DescriptorConfig& config) {
  if (config.backend == "fourier") return std::make_unique<FourierBackend>(config);
  throw std::invalid_argument("unknown descriptor backend '" + config.backend + "' (known: fourier)");
}

}  // namespace frame
