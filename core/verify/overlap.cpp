#include "core/verify/overlap.hpp"

#include "core/submap/voxel.hpp"

#include <unordered_set>

namespace frame {

// A voxel hash at inlier_m: a point is an inlier when an own point lies in its voxel or a
// face/edge/corner neighbour and within inlier_m. Exact within that radius, O(1) a query.
struct OverlapChecker::Impl {
  std::unordered_map<uint64_t, std::vector<Eigen::Vector3f>> cells;
  Eigen::Vector3f center;
  float r2 = 0, inlier2 = 0, inv = 1;
};

OverlapChecker::OverlapChecker(const Cloud& own, const Eigen::Vector3d& center, double r, double inlier_m)
    : impl_(std::make_unique<Impl>()) {
  impl_->center = center.cast<float>();
  impl_->r2 = static_cast<float>(r * r);
  impl_->inlier2 = static_cast<float>(inlier_m * inlier_m);
  impl_->inv = static_cast<float>(1.0 / inlier_m);
  impl_->cells.reserve(own.size());
  for (const auto& p : own) impl_->cells[voxel_key(p, impl_->inv)].push_back(p);
}

OverlapChecker::~OverlapChecker() = default;
OverlapChecker::OverlapChecker(OverlapChecker&&) noexcept = default;

OverlapStats OverlapChecker::check(const Cloud& peer, const Pose& T) const {
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  const float s = 1.0f / impl_->inv;
  OverlapStats st;
  for (const auto& p0 : peer) {
    const Eigen::Vector3f p = R * p0 + t;
    if ((p - impl_->center).squaredNorm() > impl_->r2) continue;
    ++st.common;
    bool hit = false;
    for (int dx = -1; dx <= 1 && !hit; ++dx)
      for (int dy = -1; dy <= 1 && !hit; ++dy)
        for (int dz = -1; dz <= 1 && !hit; ++dz) {
          const auto it = impl_->cells.find(voxel_key(p + Eigen::Vector3f(dx * s, dy * s, dz * s), impl_->inv));
          if (it == impl_->cells.end()) continue;
          for (const auto& q : it->second)
            if ((q - p).squaredNorm() <= impl_->inlier2) { hit = true; break; }
        }
    st.inliers += hit;
  }
  st.ratio = st.common ? static_cast<double>(st.inliers) / static_cast<double>(st.common) : 0.0;
  return st;
}

}  // namespace frame
