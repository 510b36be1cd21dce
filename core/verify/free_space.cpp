#include "core/verify/free_space.hpp"

#include <algorithm>
#include <cmath>

namespace frame {

PathCheck check_peer_path(const VoxelMap& own, const std::vector<Eigen::Vector3d>& peer_path,
                          const Pose& T_own_peer, double clearance_m, double step_m, double max_gap_m) {
  PathCheck out;
  const auto clearance = static_cast<float>(clearance_m);
  auto sample = [&](const Eigen::Vector3d& p) {
    ++out.samples;
    if (own.occupied_near((T_own_peer * p).cast<float>(), clearance)) ++out.collisions;
  };
  for (size_t i = 0; i < peer_path.size(); ++i) {
    sample(peer_path[i]);
    if (i + 1 == peer_path.size()) break;
    const Eigen::Vector3d d = peer_path[i + 1] - peer_path[i];
    const double len = d.norm();
    if (len > max_gap_m) continue;
    const int n = static_cast<int>(std::floor(len / step_m));
    for (int k = 1; k < n; ++k) sample(peer_path[i] + d * (k * step_m / len));
  }
  return out;
}

}  // namespace frame
