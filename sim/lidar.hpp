// LiDAR models and the scan renderer (raycasting the world from a sensor pose).
#pragma once

#include "core/common/types.hpp"
#include "sim/world.hpp"

#include <string>
#include <vector>

namespace frame::sim {

struct LidarModel {
  std::string name = "vlp16";
  int beams = 16;
  double vfov_min_deg = -15.0;   // elevation of the lowest beam
  double vfov_max_deg = 15.0;    // elevation of the highest beam (beams evenly spaced)
  double hres_deg = 0.4;         // azimuth step
  double max_range_m = 100.0;
  double min_range_m = 0.4;      // returns nearer than this (the robot itself) are dropped
  double range_noise_m = 0.015;  // standard deviation of the Gaussian range noise
  double dropout = 0.0;          // probability that a return is lost
  int columns() const;
  double elevation_deg(int beam) const;
  // The sensor as the engine is told about it (given, not estimated from the scans).
  SensorInfo sensor_info() const;
};

// Known models: vlp16 (16 beams +-15 deg), vlp16-hires (16 beams +-10 deg),
// os1-64 (64 beams +-22.5 deg), os0-128 (128 beams +-45 deg).
// Throws std::invalid_argument naming the known models otherwise.
LidarModel lidar_model(const std::string& name);
std::vector<std::string> lidar_model_names();

// One scan in the sensor frame. intensity[i] belongs to points[i].
struct SimScan {
  Cloud points;
  std::vector<float> intensity;
};

// Raycasts every beam x column from T_world_sensor. `noise_seed` fixes range noise and
// dropouts; the result does not depend on the number of threads.
// parallel: spread the rays over OpenMP threads (off when the caller already runs scans in parallel).
SimScan render_scan(const SimWorld& world, const LidarModel& lidar, const Pose& T_world_sensor, uint64_t noise_seed,
                    bool parallel = true);

}  // namespace frame::sim
