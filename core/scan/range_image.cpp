#include "core/scan/range_image.hpp"

#include <algorithm>
#include <cmath>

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

RangeImage project_band(const Cloud& scan, const Eigen::Matrix3f& R_level, const RangeImageConfig& config) {
  RangeImage img;
  img.sectors = config.sectors;
  img.rows = config.rows;
  img.rho.assign(static_cast<size_t>(img.sectors) * img.rows, 0.0f);
  img.z.assign(img.rho.size(), 0.0f);

  const float tan_lo = static_cast<float>(std::tan(config.band_low_deg * M_PI / 180.0));
  const float tan_hi = static_cast<float>(std::tan(config.band_high_deg * M_PI / 180.0));
  const float row_scale = static_cast<float>(img.rows) / (tan_hi - tan_lo);
  const float sector_scale = static_cast<float>(img.sectors / (2.0 * M_PI));
  const float min_r2 = static_cast<float>(config.min_range_m * config.min_range_m);
  const float max_r2 = static_cast<float>(config.max_range_m * config.max_range_m);
  // Only the z row of R is needed for the band test; x and y only for points that pass.
  const Eigen::RowVector3f rz = R_level.row(2);

  for (const auto& p : scan) {
    const float r2 = p.squaredNorm();
    if (r2 < min_r2 || r2 > max_r2) continue;
    const float z = rz * p;
    const float rho2 = r2 - z * z;  // rotation keeps the norm
    // tan(elevation) = z / rho in [tan_lo, tan_hi], tested without a square root first.
    if ((z < 0.0f && z * z > tan_lo * tan_lo * rho2) || (z > 0.0f && z * z > tan_hi * tan_hi * rho2)) continue;
    const float rho = std::sqrt(rho2);
    const float t = z / rho;
    if (t < tan_lo || t > tan_hi) continue;
    const float x = R_level.row(0) * p;
    const float y = R_level.row(1) * p;
    const int row = std::clamp(static_cast<int>((t - tan_lo) * row_scale), 0, img.rows - 1);
    float az = fast_atan2(y, x);
    if (az < 0.0f) az += 6.28318531f;
    const int sector = std::min(img.sectors - 1, static_cast<int>(az * sector_scale));
    const size_t cell = static_cast<size_t>(row) * img.sectors + sector;
    if (img.rho[cell] == 0.0f || rho < img.rho[cell]) {
      img.rho[cell] = rho;
      img.z[cell] = z;
    }
  }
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
