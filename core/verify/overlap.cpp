#include "core/verify/overlap.hpp"

#include "core/registration/kdtree.hpp"
#include "core/submap/voxel.hpp"

#include <Eigen/Eigenvalues>

#include <cmath>
#include <unordered_map>

namespace frame {

namespace {

struct Surfel {
  Eigen::Vector3f p;
  Eigen::Vector3f n = Eigen::Vector3f::Zero();  // unit normal of the own surface at p; zero where no plane
  bool has_n = false;                           // n is estimated on first use
  float thickness2 = 0.0f;                      // where n: the neighbourhood's variance along n (m^2)
};

// Surfels by voxel key: each cell's surfels contiguous, in the order of the input points, and
// an open-addressing table from key to cell. A normal looks up 125 cells and an inlier 27,
// most of them empty: a probe of a power-of-two table instead of a node-based map's modulo
// and pointer chase. The cells' contents and order are the map's they replace.
class Cells {
 public:
  Cells(const Cloud& points, float inv) {
    size_t capacity = 16;
    while (capacity < kSlotsPerPoint * points.size()) capacity *= 2;
    mask_ = capacity - 1;
    bits_ = 0;
    while ((size_t{1} << bits_) < capacity) ++bits_;
    slots_.assign(capacity, Slot{});
    std::vector<uint32_t> slot(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      const uint64_t key = voxel_key(points[i], inv);
      size_t h = home(key);
      while (slots_[h].key != kEmpty && slots_[h].key != key) h = (h + 1) & mask_;
      slots_[h].key = key;
      ++slots_[h].end;  // the cell's count, for now
      slot[i] = static_cast<uint32_t>(h);
    }
    uint32_t at = 0;
    for (Slot& sl : slots_) {
      sl.begin = at;
      at += sl.end;
      sl.end = sl.begin;  // filled below
    }
    surfels_.resize(points.size());
    for (size_t i = 0; i < points.size(); ++i) surfels_[slots_[slot[i]].end++].p = points[i];
  }

  // The surfels of the cell `key`, in input order (empty when it has none).
  Surfel* begin_of(uint64_t key, Surfel*& end) {
    size_t h = home(key);
    while (slots_[h].key != key) {
      if (slots_[h].key == kEmpty) return end = nullptr;
      h = (h + 1) & mask_;
    }
    end = surfels_.data() + slots_[h].end;
    return surfels_.data() + slots_[h].begin;
  }

 private:
  static constexpr uint64_t kEmpty = ~uint64_t{0};  // voxel_key() sets 63 bits at most
  // A cell's key and its surfels' range, together: one cache line a probe.
  struct Slot {
    uint64_t key = kEmpty;
    uint32_t begin = 0, end = 0;
  };
  // Table slots a point (at most one cell each): a load of at most one half keeps the probes
  // of an absent key short.
  static constexpr size_t kSlotsPerPoint = 2;
  size_t home(uint64_t key) const { return static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> (64 - bits_)) & mask_; }

  std::vector<Surfel> surfels_;
  std::vector<Slot> slots_;
  size_t mask_ = 0;
  int bits_ = 0;
};

// Normal of an own point from the own points within 2 cells (a 5x5x5 block): the
// smallest principal axis, kept only where the neighbourhood is flat enough to be a plane.
// On first use only: most own points are never the nearest to an inlier.
const Eigen::Vector3f& normal(Cells& cells, float inv, Surfel& sf) {
  if (sf.has_n) return sf.n;
  sf.has_n = true;
  const float s = 1.0f / inv, r2 = 4.0f * s * s;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero();
  int n = 0;
  int64_t kx[5], ky[5], kz[5];
  voxel_coords_around<2>(sf.p.x(), s, inv, kx);
  voxel_coords_around<2>(sf.p.y(), s, inv, ky);
  voxel_coords_around<2>(sf.p.z(), s, inv, kz);
  for (int dx = 0; dx < 5; ++dx)
    for (int dy = 0; dy < 5; ++dy)
      for (int dz = 0; dz < 5; ++dz) {
        Surfel* end = nullptr;
        for (const Surfel* o = cells.begin_of(voxel_key_of(kx[dx], ky[dy], kz[dz]), end); o != end; ++o) {
          if ((o->p - sf.p).squaredNorm() > r2) continue;
          const Eigen::Vector3d q = o->p.cast<double>();
          sum += q, sum2 += q * q.transpose(), ++n;
        }
      }
  if (n < 5) return sf.n;
  const Eigen::Vector3d mean = sum / n;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(sum2 / n - mean * mean.transpose());
  if (es.eigenvalues()(0) > 0.1 * es.eigenvalues()(1)) return sf.n;  // an edge or clutter, not a plane
  sf.n = es.eigenvectors().col(0).cast<float>();
  sf.thickness2 = static_cast<float>(std::max(0.0, es.eigenvalues()(0)));
  return sf.n;
}

// The thickness (m^2) of the cloud in `cells` at its point p: its neighbourhood's variance
// along the normal, as an own surfel's; negative where the neighbourhood is no plane.
float thickness2_at(Cells& cells, float inv, const Eigen::Vector3f& p) {
  Surfel* end = nullptr;
  for (const Surfel* sf = cells.begin_of(voxel_key(p, inv), end); sf != end; ++sf) {
    if (sf->p != p) continue;
    Surfel probe = *sf;
    return normal(cells, inv, probe).isZero() ? -1.0f : probe.thickness2;
  }
  return -1.0f;
}

}  // namespace

ReverseOverlap reverse_overlap(const Cloud& own, const Cloud& peer, const Pose& T, const Eigen::Vector3d& peer_centre,
                               double r, double inlier_m, double max_correspondence_m) {
  ReverseOverlap out;
  if (own.empty() || peer.empty()) return out;
  Cloud moved;
  moved.reserve(peer.size());
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  for (const auto& p : peer) moved.push_back(R * p + t);
  const KdTree tree(moved);
  const Eigen::Vector3f centre = (T * peer_centre).cast<float>();
  const float r2 = static_cast<float>(r * r), inlier2 = static_cast<float>(inlier_m * inlier_m);
  const float corr2 = static_cast<float>(max_correspondence_m * max_correspondence_m);
  double ss = 0.0;
  size_t corresponded = 0;
  for (const auto& q : own) {
    if ((q - centre).squaredNorm() > r2) continue;
    ++out.common;
    float d2 = 0.0f;
    if (nearest_within(tree, q, corr2, &d2) < 0) continue;
    ss += d2, ++corresponded;
    if (d2 <= inlier2) ++out.inliers;
  }
  out.ratio = out.common ? static_cast<double>(out.inliers) / static_cast<double>(out.common) : 0.0;
  out.rmse_m = corresponded ? std::sqrt(ss / static_cast<double>(corresponded)) : 0.0;
  return out;
}

// A voxel hash at inlier_m: a point is an inlier when an own point lies in its voxel or a
// face/edge/corner neighbour and within inlier_m. Exact within that radius, O(1) a query.
struct OverlapChecker::Impl {
  Impl(const Cloud& own, float inv) : cells(own, inv), inv(inv) {}
  Cells cells;
  Eigen::Vector3f center;
  float r2 = 0, inlier2 = 0, inv = 1;
};

OverlapChecker::OverlapChecker(const Cloud& own, const Eigen::Vector3d& center, double r, double inlier_m)
    : impl_(std::make_unique<Impl>(own, static_cast<float>(1.0 / inlier_m))) {
  impl_->center = center.cast<float>();
  impl_->r2 = static_cast<float>(r * r);
  impl_->inlier2 = static_cast<float>(inlier_m * inlier_m);
}

OverlapChecker::~OverlapChecker() = default;
OverlapChecker::OverlapChecker(OverlapChecker&&) noexcept = default;

OverlapStats OverlapChecker::check(const Cloud& peer, const Pose& T) const {
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  const float s = 1.0f / impl_->inv;
  const float patch_inv = static_cast<float>(1.0 / kSurfacePatchM);
  OverlapStats st;
  // Signed distances to the own surface, normals turned towards the sphere centre (inside
  // a tunnel: towards the sensor), so that one patch's offsets share a sign; summed per patch.
  struct Patch { double sum = 0.0, sum2 = 0.0; int n = 0; };
  std::unordered_map<uint64_t, Patch> patches;
  double thickness2 = 0.0;
  std::vector<size_t> measured;  // peer points measured against an own plane
  for (size_t i = 0; i < peer.size(); ++i) {
    const Eigen::Vector3f& p0 = peer[i];
    const Eigen::Vector3f p = R * p0 + t;
    if ((p - impl_->center).squaredNorm() > impl_->r2) continue;
    ++st.common;
    Surfel* nearest = nullptr;
    float best = impl_->inlier2;
    int64_t kx[3], ky[3], kz[3];
    voxel_coords_around<1>(p.x(), s, impl_->inv, kx);
    voxel_coords_around<1>(p.y(), s, impl_->inv, ky);
    voxel_coords_around<1>(p.z(), s, impl_->inv, kz);
    for (int dx = 0; dx < 3; ++dx)
      for (int dy = 0; dy < 3; ++dy)
        for (int dz = 0; dz < 3; ++dz) {
          Surfel* end = nullptr;
          for (Surfel* q = impl_->cells.begin_of(voxel_key_of(kx[dx], ky[dy], kz[dz]), end); q != end; ++q) {
            const float d2 = (q->p - p).squaredNorm();
            if (d2 <= best) best = d2, nearest = q;
          }
        }
    if (!nearest) continue;
    ++st.inliers;
    const Eigen::Vector3f& n = normal(impl_->cells, impl_->inv, *nearest);
    if (n.isZero()) continue;
    const float side = n.dot(impl_->center - nearest->p) < 0.0f ? -1.0f : 1.0f;
    const double d = side * n.dot(p - nearest->p);
    thickness2 += nearest->thickness2;
    measured.push_back(i);
    Patch& pa = patches[voxel_key(nearest->p, patch_inv)];
    pa.sum += d, pa.sum2 += d * d, ++pa.n;
  }
  st.ratio = st.common ? static_cast<double>(st.inliers) / static_cast<double>(st.common) : 0.0;
  double ss = 0.0, offset_ss = 0.0;
  size_t on_planes = 0, in_patches = 0;
  for (const auto& [key, pa] : patches) {
    ss += pa.sum2;
    on_planes += static_cast<size_t>(pa.n);
    if (pa.n < kMinPatchInliers) continue;
    offset_ss += pa.sum * pa.sum / pa.n;
    in_patches += static_cast<size_t>(pa.n);
  }
  st.surface_rms_m = on_planes ? std::sqrt(ss / static_cast<double>(on_planes)) : 0.0;
  st.surface_points = on_planes;
  st.surface_noise_m = on_planes ? std::sqrt(thickness2 / static_cast<double>(on_planes)) : 0.0;
  if (!measured.empty()) {
    Cells peer_cells(peer, impl_->inv);
    const size_t stride = (measured.size() + kPeerThicknessSamples - 1) / kPeerThicknessSamples;
    double peer2 = 0.0;
    size_t sampled = 0;
    for (size_t k = 0; k < measured.size(); k += stride) {
      const float t2 = thickness2_at(peer_cells, impl_->inv, peer[measured[k]]);
      if (t2 < 0.0f) continue;
      peer2 += t2, ++sampled;
    }
    st.peer_noise_m = sampled ? std::sqrt(peer2 / static_cast<double>(sampled)) : 0.0;
  }
  st.surface_bend_m = in_patches ? std::sqrt(offset_ss / static_cast<double>(in_patches)) : 0.0;
  st.surface_bend_points = in_patches;
  return st;
}

}  // namespace frame
