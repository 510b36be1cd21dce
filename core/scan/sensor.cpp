#include "core/scan/sensor.hpp"

#include <algorithm>
#include <cmath>

namespace frame {
namespace {

constexpr double kBinDeg = 0.05;  // histogram resolution: HDL-64 rings are ~0.33 deg apart
constexpr int kBins = static_cast<int>(180.0 / kBinDeg);

int elevation_bin(double e_deg) { return std::clamp(static_cast<int>((e_deg + 90.0) / kBinDeg), 0, kBins - 1); }
double bin_center(int b) { return -90.0 + (b + 0.5) * kBinDeg; }

// Sensor-frame elevation histogram, smoothed at 0.1 deg. Real rings are bands, not lines:
// the beam origins sit off the sensor axis (Ouster: 28 mm; Velodyne: per-laser offsets),
// so a ring's measured elevation drifts by about offset / range: a degree within 1.5 m.
std::vector<double> elevation_histogram(const Cloud& scan) {
  constexpr float kRingRange = 1.5f;  // and the sensor body and the operator
  const float min_r2 = kRingRange * kRingRange;
  std::vector<double> h(kBins, 0.0);
  for (const auto& p : scan)
    if (p.squaredNorm() >= min_r2) h[elevation_bin(elevation_deg(p))] += 1.0;
  constexpr int kSigma = 2;
  std::vector<double> s(kBins, 0.0);
  for (int b = 3 * kSigma; b + 3 * kSigma < kBins; ++b)
    for (int d = -3 * kSigma; d <= 3 * kSigma; ++d) s[b] += h[b + d] * std::exp(-0.5 * d * d / (kSigma * kSigma));
  return s;
}

// The dominant ring spacing (bins, refined below a bin by a parabola): the lag in 0.2..3 deg
// that maximises the histogram's autocorrelation. 0 when there is no periodic structure.
double ring_spacing(const std::vector<double>& h) {
  double mean = 0.0;
  int lo = kBins, hi = 0;
  for (int b = 0; b < kBins; ++b)
    if (h[b] > 0.0) lo = std::min(lo, b), hi = std::max(hi, b);
  if (hi - lo < 80) return 0;
  for (int b = lo; b <= hi; ++b) mean += h[b];
  mean /= (hi - lo + 1);
  double zero_lag = 0.0;
  for (int b = lo; b <= hi; ++b) zero_lag += (h[b] - mean) * (h[b] - mean);
  if (zero_lag <= 0.0) return 0;
  std::vector<double> ac(61, 0.0);
  for (int lag = 4; lag <= 60; ++lag)
    for (int b = lo; b + lag <= hi; ++b) ac[lag] += (h[b] - mean) * (h[b + lag] - mean);
  std::vector<int> maxima;
  double top = 0.0;
  for (int lag = 5; lag < 60; ++lag)
    if (ac[lag] > ac[lag - 1] && ac[lag] >= ac[lag + 1]) maxima.push_back(lag), top = std::max(top, ac[lag]);
  // A ring pattern correlates clearly with itself one spacing away. Unevenly spaced rings
  // (alternating 1.3 / 1.7 deg) correlate best two spacings away: take the shortest lag
  // that correlates about as well.
  if (top < 0.1 * zero_lag) return 0;
  for (int lag : maxima)
    if (ac[lag] >= 0.3 * top) {
      const double den = ac[lag - 1] - 2.0 * ac[lag] + ac[lag + 1];
      return lag + (den < 0.0 ? 0.5 * (ac[lag - 1] - ac[lag + 1]) / den : 0.0);
    }
  return 0;
}

// The value a fraction f of the way through the sorted elevations.
double elevation_quantile(const std::vector<double>& hist, double f) {
  double total = 0.0;
  for (double v : hist) total += v;
  double acc = 0.0;
  for (int b = 0; b < kBins; ++b) {
    acc += hist[b];
    if (acc >= f * total) return bin_center(b);
  }
  return bin_center(kBins - 1);
}

// The outermost rings: the first local maximum of the histogram from either end that holds
// a real share of the points (a few stray points beyond the field of view are not a ring).
bool is_ring_peak(const std::vector<double>& h, int b, double min_height) {
  return b > 0 && b + 1 < kBins && h[b] >= min_height && h[b] >= h[b - 1] && h[b] >= h[b + 1];
}
double ring_min_height(const std::vector<double>& h) {
  double total = 0.0;
  for (double v : h) total += v;
  return 2e-4 * total;  // sky-facing rings return few points
}
int lowest_ring(const std::vector<double>& h) {
  const double m = ring_min_height(h);
  for (int b = 1; b + 1 < kBins; ++b)
    if (is_ring_peak(h, b, m)) return b;
  return 0;
}
int highest_ring(const std::vector<double>& h) {
  const double m = ring_min_height(h);
  for (int b = kBins - 2; b > 0; --b)
    if (is_ring_peak(h, b, m)) return b;
  return kBins - 1;
}

}  // namespace

SensorInfo estimate_sensor(const Cloud& scan) {
  SensorInfo info;
  info.estimated = true;
  const std::vector<double> h = elevation_histogram(scan);
  const double spacing = ring_spacing(h);
  if (spacing > 0) {
    const int lo = lowest_ring(h), hi = highest_ring(h);
    info.vfov_min_deg = bin_center(lo);
    info.vfov_max_deg = bin_center(hi);
    // Even spacing assumed: an HDL-64's two blocks (0.33 and 0.5 deg) come out within 10 %.
    info.beams = static_cast<int>(std::lround(static_cast<double>(hi - lo) / spacing)) + 1;
  } else {
    info.beams = 0;
    info.vfov_min_deg = elevation_quantile(h, 0.005);
    info.vfov_max_deg = elevation_quantile(h, 0.995);
  }
  float max_r2 = 0.0f;
  for (const auto& p : scan) max_r2 = std::max(max_r2, p.squaredNorm());
  if (max_r2 > 0.0f) info.max_range_m = std::sqrt(static_cast<double>(max_r2));
  return info;
}

Cloud thin_to_beams(const Cloud& scan, int beams, double vfov_min_deg, double vfov_max_deg) {
  if (beams <= 0 || scan.empty()) return {};
  const std::vector<double> h = elevation_histogram(scan);
  const double spacing = ring_spacing(h);
  // Windows [lo, hi) in degrees, one a simulated beam.
  std::vector<std::pair<double, double>> windows;
  for (int k = 0; k < beams; ++k) {
    const double e = beams == 1 ? 0.5 * (vfov_min_deg + vfov_max_deg)
                                : vfov_min_deg + k * (vfov_max_deg - vfov_min_deg) / (beams - 1);
    if (spacing == 0) {
      windows.emplace_back(e - 0.2, e + 0.2);
      continue;
    }
    // Snap to the densest elevation within half a ring spacing (the real ring the beam
    // stands for), and keep one ring spacing around it: a ring spreads with range, so a
    // narrow window would keep it only at some ranges and leave whole sectors empty.
    const int b = elevation_bin(e), half = static_cast<int>(spacing / 2);
    int c = b;
    for (int d = -half; d <= half; ++d)
      if (b + d >= 0 && b + d < kBins && h[b + d] > h[c]) c = b + d;
    if (h[c] <= 0.0) continue;  // the dense sensor does not look there
    windows.emplace_back(bin_center(c) - 0.5 * spacing * kBinDeg, bin_center(c) + 0.5 * spacing * kBinDeg);
  }
  std::sort(windows.begin(), windows.end());
  windows.erase(std::unique(windows.begin(), windows.end()), windows.end());

  Cloud out;
  out.reserve(scan.size() / 4);
  for (const auto& p : scan) {
    const double e = elevation_deg(p);
    for (const auto& w : windows)
      if (e >= w.first && e < w.second) {
        out.push_back(p);
        break;
      }
  }
  return out;
}

}  // namespace frame
