// Inlier ratio over the common volume of the two spheres. GICP's own inlier ratio counts
// every source point, but two spheres centred metres apart only share part of their
// volume: normalising by the peer points that fall inside the own sphere makes the
// figure mean "how much of what both robots saw agrees".
#pragma once

#include "core/common/types.hpp"

#include <memory>

namespace frame {

struct OverlapStats {
  size_t common = 0;         // peer points (in the own frame) inside the own sphere
  size_t inliers = 0;        // of those, with an own point within inlier_m
  double ratio = 0.0;        // inliers / common
  // RMS distance of the inliers to the own surface (the plane through the nearest own
  // point): the fine-scale fit. The inlier ratio at 0.3 m cannot tell a place from its
  // look-alike; the wall's roughness can, because it never repeats.
  double surface_rms_m = 0.0;
};

class OverlapChecker {
 public:
  // own_sphere: the own sphere points; center/r: the sphere that was cut.
  OverlapChecker(const Cloud& own_sphere, const Eigen::Vector3d& center, double r, double inlier_m);
  ~OverlapChecker();
  OverlapChecker(OverlapChecker&&) noexcept;
  // Not thread-safe: the own surface normals are estimated on first use.
  OverlapStats check(const Cloud& peer_sphere, const Pose& T_own_peer) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace frame
