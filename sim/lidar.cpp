#include "sim/lidar.hpp"

#include "sim/rng.hpp"

#include <cmath>
#include <stdexcept>

namespace frame::sim {

SensorInfo LidarModel::sensor_info() const {
  SensorInfo s;
  s.beams = beams;
  s.vfov_min_deg = vfov_min_deg;
  s.vfov_max_deg = vfov_max_deg;
  s.max_range_m = max_range_m;
  s.estimated = false;
  return s;
}

int LidarModel::columns() const { return std::max(1, static_cast<int>(std::lround(360.0 / hres_deg))); }

double LidarModel::elevation_deg(int beam) const {
  if (beams <= 1) return 0.5 * (vfov_min_deg + vfov_max_deg);
  return vfov_min_deg + (vfov_max_deg - vfov_min_deg) * beam / (beams - 1);
}

std::vector<std::string> lidar_model_names() { return {"vlp16", "vlp16-hires", "os1-64", "os0-128"}; }

LidarModel lidar_model(const std::string& name) {
  LidarModel m;
  m.name = name;
  // Azimuth steps are coarser than the real sensors' finest mode (vlp16 0.2 deg at 10 Hz)
  // to keep keyframes light; --hres restores any resolution.
  if (name == "vlp16") {
    m.beams = 16, m.vfov_min_deg = -15, m.vfov_max_deg = 15, m.hres_deg = 0.4, m.max_range_m = 100;
  } else if (name == "vlp16-hires") {
    m.beams = 16, m.vfov_min_deg = -10, m.vfov_max_deg = 10, m.hres_deg = 0.4, m.max_range_m = 100;
  } else if (name == "os1-64") {
    m.beams = 64, m.vfov_min_deg = -22.5, m.vfov_max_deg = 22.5, m.hres_deg = 360.0 / 1024, m.max_range_m = 120;
  } else if (name == "os0-128") {
    m.beams = 128, m.vfov_min_deg = -45, m.vfov_max_deg = 45, m.hres_deg = 360.0 / 1024, m.max_range_m = 50;
  } else {
    std::string known;
    for (const auto& n : lidar_model_names()) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown lidar model '" + name + "' (known: " + known + ")");
  }
  return m;
}

SimScan render_scan(const SimWorld& world, const LidarModel& lidar, const Pose& T_world_sensor, uint64_t noise_seed,
                    bool parallel) {
  const int cols = lidar.columns(), beams = lidar.beams;
  const int n = cols * beams;
  std::vector<float> range(n, -1.0f), inten(n, 0.0f);
  std::vector<Eigen::Vector3f> dirs_s(n);
  const Eigen::Matrix3d R = T_world_sensor.linear();
  const Eigen::Vector3d o = T_world_sensor.translation();
  std::vector<double> ce(beams), se(beams);
  for (int b = 0; b < beams; ++b) {
    const double el = lidar.elevation_deg(b) * M_PI / 180.0;
    ce[b] = std::cos(el), se[b] = std::sin(el);
  }
#pragma omp parallel for schedule(dynamic, 16) if (parallel)
  for (int c = 0; c < cols; ++c) {
    const double az = 2.0 * M_PI * c / cols;
    const double ca = std::cos(az), sa = std::sin(az);
    for (int b = 0; b < beams; ++b) {
      const int i = c * beams + b;
      const Eigen::Vector3d ds(ce[b] * ca, ce[b] * sa, se[b]);
      dirs_s[i] = ds.cast<float>();
      const uint64_t h = hash_combine(noise_seed, static_cast<uint64_t>(i));
      if (lidar.dropout > 0 && unit_from_hash(h) < lidar.dropout) continue;
      const Eigen::Vector3d dw = R * ds;
      const double t = raycast(world, o, dw, lidar.max_range_m);
      if (t < 0) continue;
      const double r = t + lidar.range_noise_m * gaussian_from_hash(splitmix64(h ^ 0xC0FFEEull));
      if (r < lidar.min_range_m || r > lidar.max_range_m) continue;
      range[i] = static_cast<float>(r);
      // Intensity: rock albedo, dimmer with range.
      const double a = albedo(world, o + t * dw);
      inten[i] = static_cast<float>(std::clamp(a * (1.0 - 0.6 * t / lidar.max_range_m), 0.0, 1.0));
    }
  }
  SimScan out;
  out.points.reserve(n);
  out.intensity.reserve(n);
  for (int i = 0; i < n; ++i) {
    if (range[i] < 0) continue;
    out.points.push_back(range[i] * dirs_s[i]);
    out.intensity.push_back(inten[i]);
  }
  return out;
}

}  // namespace frame::sim
