// Robot paths through the tunnel graph: routes (walks over the graph), their smoothed
// centre line, and the keyframe poses of one platform along a stretch of it.
#pragma once

#include "core/common/types.hpp"
#include "sim/rng.hpp"
#include "sim/world.hpp"

#include <functional>
#include <vector>

namespace frame::sim {

struct Route {
  std::vector<int> nodes;   // nodes.size() == tunnels.size() + 1
  std::vector<int> tunnels;
  double length = 0.0;
};

// Random walk from `start` preferring the least-visited tunnel (so it explores before it
// repeats), turning back only at dead ends. `allowed` filters tunnels (empty = all).
// `prefix` (optional) is walked first.
Route explore_route(const SimWorld& w, int start, double length, Rng& rng,
                    const std::function<bool(int)>& allowed = {}, const Route* prefix = nullptr);

// The route's centre line, sampled every 0.25 m and smoothed so that corners are cut the
// way a robot cuts them. Attributes are interpolated by arc length.
struct CentreLine {
  std::vector<Eigen::Vector3d> pos;  // floor centre (z = floor height)
  std::vector<double> width, height;
  std::vector<double> s;             // arc length
  double length() const { return s.empty() ? 0.0 : s.back(); }
  Eigen::Vector3d at(double arc) const;
  double width_at(double arc) const;
  double height_at(double arc) const;
  Eigen::Vector2d tangent(double arc) const;  // unit xy direction of travel along the route
};
CentreLine centre_line(const SimWorld& w, const Route& r);

// Motion style of a platform.
struct PlatformMotion {
  bool aerial = false;
  double lateral_offset = 0.0;   // metres, left of the route's direction
  double wobble = 0.3;           // amplitude of the lateral meander (fraction of half width, capped)
};

// Keyframe poses (T_world_sensor) along [s_begin, s_begin + (n-1)*spacing] of the line,
// driven backwards when `reverse`. rng draws the platform's oscillation phases.
std::vector<Pose> keyframe_poses(const CentreLine& line, double s_begin, int n, double spacing, bool reverse,
                                 const PlatformMotion& motion, Rng& rng);

// Distance in xy from a point to a tunnel's axis.
double point_tunnel_distance(const SimWorld& w, int tunnel, const Eigen::Vector2d& p);
double tunnel_tunnel_distance(const SimWorld& w, int a, int b);

}  // namespace frame::sim
