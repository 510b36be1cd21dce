#include "core/verify/free_space.hpp"

#include <algorithm>
#include <cmath>

namespace frame {

std::vector<PathSample> sample_peer_path(const std::vector<Eigen::Vector3d>& peer_path, double step_m,
                                         double max_gap_m) {
  std::vector<PathSample> out;
  double arc = 0.0;
  for (size_t i = 0; i < peer_path.size(); ++i) {
    out.push_back({peer_path[i], arc});
    if (i + 1 == peer_path.size()) break;
    const Eigen::Vector3d d = peer_path[i + 1] - peer_path[i];
    const double len = d.norm();
    if (len <= max_gap_m) {
      const int n = static_cast<int>(std::floor(len / step_m));
      for (int k = 1; k < n; ++k) out.push_back({peer_path[i] + d * (k * step_m / len), arc + k * step_m});
    }
    arc += len;
  }
  return out;
}

namespace {

// Shifts tried for a graze, per unit of the allowance: 8 directions across the path, at
// half and the whole allowance.
constexpr int kGrazeDirections = 8;
constexpr double kGrazeFractions[] = {0.5, 1.0};

// Whether samples [first, last], mapped by T and moved by v, all keep clear.
bool clear(const VoxelMap& own, const std::vector<PathSample>& s, size_t first, size_t last, const Pose& T,
           const Eigen::Vector3d& v, float clearance) {
  for (size_t j = first; j <= last; ++j)
    if (own.occupied_near((T * s[j].p + v).cast<float>(), clearance)) return false;
  return true;
}

bool grazes(const VoxelMap& own, const std::vector<PathSample>& s, size_t i, const Pose& T, float clearance,
            const PathBend& bend) {
  const double allowance = std::min(bend.m_per_m * (s[i].p - bend.site).norm(), bend.max_m);
  if (allowance <= 0.0) return false;
  size_t first = i, last = i;
  while (first > 0 && s[i].arc_m - s[first - 1].arc_m <= bend.window_m) --first;
  while (last + 1 < s.size() && s[last + 1].arc_m - s[i].arc_m <= bend.window_m) ++last;
  // Across the path: two axes perpendicular to its direction here (own map frame).
  Eigen::Vector3d dir = T.linear() * (s[last].p - s[first].p);
  if (dir.norm() < 1e-6) dir = Eigen::Vector3d::UnitX();
  dir.normalize();
  const Eigen::Vector3d a = dir.unitOrthogonal(), b = dir.cross(a);
  for (double f : kGrazeFractions)
    for (int k = 0; k < kGrazeDirections; ++k) {
      const double angle = 2.0 * M_PI * k / kGrazeDirections;
      const Eigen::Vector3d v = f * allowance * (std::cos(angle) * a + std::sin(angle) * b);
      if (clear(own, s, first, last, T, v, clearance)) return true;
    }
  return false;
}

}  // namespace

PathCheck check_peer_path(const VoxelMap& own, const std::vector<Eigen::Vector3d>& peer_path,
                          const Pose& T_own_peer, double clearance_m, double step_m, double max_gap_m) {
  return check_peer_path(own, peer_path, T_own_peer, clearance_m, PathBend{}, SIZE_MAX, step_m, max_gap_m);
}

PathCheck check_peer_path(const VoxelMap& own, const std::vector<Eigen::Vector3d>& peer_path,
                          const Pose& T_own_peer, double clearance_m, const PathBend& bend, size_t stop_after,
                          double step_m, double max_gap_m) {
  PathCheck out;
  const auto clearance = static_cast<float>(clearance_m);
  const std::vector<PathSample> s = sample_peer_path(peer_path, step_m, max_gap_m);
  out.samples = s.size();
  for (size_t i = 0; i < s.size(); ++i) {
    if (!own.occupied_near((T_own_peer * s[i].p).cast<float>(), clearance)) continue;
    if (out.collisions <= stop_after && grazes(own, s, i, T_own_peer, clearance, bend)) ++out.grazes;
    else ++out.collisions;
  }
  return out;
}

}  // namespace frame
