// The levelled, 360 deg range image of one keyframe, restricted to the elevation band
// near horizontal that every sensor sees. It is what the descriptor is computed from.
#pragma once

#include "core/common/types.hpp"

#include <vector>

namespace frame {

// Rotation that levels a sensor-frame scan: p_leveled = R * p_sensor with
// R = L^-1 * T_map_sensor (rotation part), L = leveled_frame(T_map_sensor).
// Removes roll and pitch, keeps the keyframe's yaw.
Eigen::Matrix3f leveling_rotation(const Pose& T_map_sensor);

struct RangeImageConfig {
  int sectors = 120;           // azimuth columns over 360 deg
  int rows = 16;               // elevation rows over [band_low, band_high]
  double band_low_deg = -6.0;  // levelled elevation band (deg)
  double band_high_deg = 10.0;
  double min_range_m = 0.8;
  double max_range_m = 60.0;
};

// cell(row, sector) = nearest horizontal distance (m) of the levelled points in that cell,
// 0 when the cell saw nothing, and that point's levelled height z (m, sensor at 0).
// Column s covers azimuth [s, s+1) * 360/sectors deg from +x.
// Rows are even in tan(elevation), which is even in elevation to 1 % over +-10 deg.
// Points with a range outside [min_range, max_range] are ignored.
struct RangeImage {
  int sectors = 0;
  int rows = 0;
  std::vector<float> rho;  // row-major: rho[row * sectors + sector]
  std::vector<float> z;    // same layout
  float at(int row, int sector) const { return rho[static_cast<size_t>(row) * sectors + sector]; }
};

// The image of a scan that saw nothing: config's size, every cell 0.
RangeImage blank_range_image(const RangeImageConfig& config);

RangeImage project_band(const Cloud& scan, const Eigen::Matrix3f& R_level, const RangeImageConfig& config);

// The image without its floor and ceiling returns (their cells set to 0): where they cut
// the band depends on the sensor's height and beam pattern (a ground robot's -5 deg beam
// meets the floor 5.7 m out, an aerial robot's 2 m up at 23 m), the walls do not. Two cells
// of a sector lie on one near-horizontal surface when they are far apart in range but not
// in height (grades up to 8.5 deg, the steepest mine ramps); a cell that also lies on a
// steep surface with another cell (a wall's foot) stays.
RangeImage drop_floor_and_ceiling(RangeImage img);

// atan2 to about 1e-5 rad, several times faster than std::atan2: the projection calls it
// once a point.
float fast_atan2(float y, float x);

}  // namespace frame
