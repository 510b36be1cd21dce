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
  size_t surface_points = 0;  // the inliers measured against an own plane: surface_rms_m's sample
  // The own map's own thickness there: RMS distance of the own points to the plane through
  // their neighbours, at the surfels the inliers were measured against. A right fit cannot
  // lie closer to the own surface than the surface is thick: a map blurred by drift
  // (successive scans placed a few cm apart) is thick, a map of a still sensor is thin.
  double surface_noise_m = 0.0;
  // The peer map's own thickness there, measured as the own one is (against the peer's
  // neighbours of sampled inliers, in the peer frame: a rigid motion does not change it).
  // Both maps drift: a right fit lies as far from the own surface as the two are thick
  // together, and the peer's may be the thicker (it drove further since its last fix).
  double peer_noise_m = 0.0;
  // RMS of the mean offsets of the surface patches (kSurfacePatchM) along the own normal:
  // how far the two maps bend from the one rigid transform inside the sphere (reported,
  // not checked). Measured on the simulator's 0.5 % drift: right fits 0.009-0.032 m,
  // wrong ones 0.050-0.085 m.
  double surface_bend_m = 0.0;
  size_t surface_bend_points = 0;  // the inliers of the patches surface_bend_m was measured over
};

// The side of a surface patch (m): large against the sphere's point spacing (0.25 m voxels:
// ~16 points a patch of wall), small against a sphere.
inline constexpr double kSurfacePatchM = 1.0;
// The peer's thickness is sampled at this many inliers at most (spread evenly): an RMS over
// a few hundred surfels is as good as over all of them, at a fraction of the look-ups.
inline constexpr size_t kPeerThicknessSamples = 512;
// A patch with fewer inliers than this has no mean worth reporting.
inline constexpr int kMinPatchInliers = 6;

// The common volume measured the other way round: from the own side. Where the own map is
// the sparser (a 16-beam own robot against a 64-beam peer), peer points between the own
// rings have no own point within inlier_m although the fit is right, so the figures above
// understate it; each own point of a right fit still has a peer point next to it.
struct ReverseOverlap {
  size_t common = 0;         // own points inside the peer sphere (under T_own_peer)
  size_t inliers = 0;        // of those, with a peer point within inlier_m
  double ratio = 0.0;        // inliers / common
  // RMS distance of the own points in the peer sphere to their nearest peer point, over
  // those with one within max_correspondence_m: GICP's RMSE with the roles swapped.
  double rmse_m = 0.0;
};

// own_sphere: own points (own frame); peer_sphere: peer points (peer frame), the sphere of
// radius r cut around peer_centre (peer frame).
ReverseOverlap reverse_overlap(const Cloud& own_sphere, const Cloud& peer_sphere, const Pose& T_own_peer,
                               const Eigen::Vector3d& peer_centre, double r, double inlier_m,
                               double max_correspondence_m);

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
