// The descriptor seam: a backend turns one levelled keyframe scan into (q, w) and
// estimates the yaw between two keyframes from their w. The default backend is
// handcrafted; a learned one (OREOS/3DEG-style) plugs in behind the same interface.
#pragma once

#include "core/common/types.hpp"

#include <memory>
#include <string>
#include <vector>

namespace frame {

struct YawEstimate {
  double yaw_rad = 0.0;  // dtheta: p_own_leveled = Rz(dtheta) * p_peer_leveled
  double score = 0.0;    // backend-specific confidence, higher is better, in [0, 1]
};

struct DescriptorConfig {
  std::string backend = "fourier";  // the registry name of the backend
  int sectors = 120;                // azimuth bins of the range image (w resolution), <= 128
  int rows = 16;                    // elevation bins of the band (1 deg)
  // The levelled elevation band every sensor sees (a 16-beam +-10 deg one too):
  // [max(-band_deg, band_floor_deg), +band_deg]. The floor keeps the band above the ground's
  // grazing returns, whose range depends on the beam pattern and the sensor height.
  double band_deg = 10.0;
  double band_floor_deg = -6.0;
  double max_range_m = 60.0;
  double min_range_m = 0.8;         // drops the robot itself and the operator
};

class DescriptorBackend {
 public:
  virtual ~DescriptorBackend() = default;
  virtual std::string name() const = 0;
  virtual int q_size() const = 0;
  virtual int w_size() const = 0;

  // scan: points in the sensor frame; T_map_sensor: its pose (only roll/pitch are used
  // to level the scan, so the result does not depend on the map frame).
  virtual Descriptor compute(const Cloud& scan, const Pose& T_map_sensor,
                             const SensorInfo& sensor) const = 0;

  // Yaw of peer relative to own, from the orientation-specific vectors.
  virtual YawEstimate estimate_yaw(const Descriptor& own, const Descriptor& peer) const = 0;

  // The best few distinct yaws, best first. A tunnel looks alike from both ends, so its
  // profiles correlate at dtheta and dtheta + 180 deg: registration decides between them.
  // The default offers only estimate_yaw's answer.
  virtual std::vector<YawEstimate> estimate_yaws(const Descriptor& own, const Descriptor& peer,
                                                 int max_peaks) const {
    return {estimate_yaw(own, peer)};
  }
};

// Throws std::invalid_argument naming the backend when it is unknown.
std::unique_ptr<DescriptorBackend> make_descriptor_backend(const DescriptorConfig& config);

}  // namespace frame
