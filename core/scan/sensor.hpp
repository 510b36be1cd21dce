// What a scan says about the sensor that took it, and simulating a coarser sensor.
#pragma once

#include "core/common/types.hpp"

#include <vector>

namespace frame {

// Sensor-frame elevation (deg) of a point: 0 = horizontal, + = up.
inline double elevation_deg(const Eigen::Vector3f& p) {
  return std::atan2(static_cast<double>(p.z()), std::hypot(p.x(), p.y())) * 180.0 / M_PI;
}

// Beam count and vertical field of view from the sensor-frame elevation histogram: the
// ring spacing is its autocorrelation period, the field of view its outermost rings, and
// beams = extent / spacing + 1 (even spacing assumed; an HDL-64 comes out within 10 %).
// When no ring structure is found (a non-spinning or merged cloud) beams = 0 and the field
// of view is the robust (0.5 %..99.5 %) elevation extent.
SensorInfo estimate_sensor(const Cloud& scan);

// Simulates a `beams`-beam sensor with evenly spaced beams in [vfov_min, vfov_max] (deg)
// from a denser scan: keeps the points within a small tolerance of each simulated beam.
// Each simulated beam is snapped to the densest elevation within half a dense ring spacing
// and keeps one dense ring spacing around it, i.e. one whole dense ring (real rings spread
// with range; a narrow window would keep a ring only at some ranges). Beams where the dense
// scan has no points are dropped. A scan without ring structure is cut with a +-0.2 deg
// window around the exact beam elevations instead.
Cloud thin_to_beams(const Cloud& scan, int beams, double vfov_min_deg, double vfov_max_deg);

}  // namespace frame
