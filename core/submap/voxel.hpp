// Voxel grids: downsampling a cloud, and the robot's accumulated map.
#pragma once

#include "core/common/types.hpp"

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <vector>
#include <unordered_map>

namespace frame {

// floor(x) for finite x within int64 range. std::floor is a libm call on the baseline x86-64
// target (no SSE4.1 round instruction), and keys are computed for every point loaded.
inline int64_t floor_to_int(float x) {
  const auto i = static_cast<int64_t>(x);  // truncates towards zero
  return i - static_cast<int64_t>(x < static_cast<float>(i));
}

// Zero-filled memory from fresh pages, for tables probed at random (voxel indices). Blocks
// of kHugePageTableBytes and more are mapped on their own, aligned to 2 MB and advised for
// transparent huge pages: a robot map's 16-32 MB table takes one page fault a 2 MB page
// instead of one a 4 KB page, and its random probes stay within the TLB's reach. Smaller
// blocks come from calloc (the merge makes and drops its small sphere grids by the dozen,
// and the heap keeps those pages). Throws std::bad_alloc.
constexpr size_t kHugePageTableBytes = size_t{8} << 20;
void* allocate_zeroed_table(size_t bytes);
// Releases a block of allocate_zeroed_table(bytes), given the same bytes.
void free_zeroed_table(void* p, size_t bytes);

// An allocator whose new elements are zero bytes that nobody wrote (allocate_zeroed_table),
// value-initialisation skipped: a table of tens of MB costs only the pages a query or an
// insertion touches, not a pass filling it first. For trivial types whose value-initialised
// state is all zero bytes only.
template <class T>
struct ZeroPageAllocator {
  using value_type = T;
  ZeroPageAllocator() = default;
  template <class U>
  ZeroPageAllocator(const ZeroPageAllocator<U>&) {}
  T* allocate(size_t n) {
    if (n > SIZE_MAX / sizeof(T)) throw std::bad_alloc();
    return static_cast<T*>(allocate_zeroed_table(n * sizeof(T)));
  }
  void deallocate(T* p, size_t n) { free_zeroed_table(p, n * sizeof(T)); }
  template <class U>
  void construct(U*) {}  // already zero
  template <class U, class... Args>
  void construct(U* p, Args&&... args) { ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...); }
  template <class U>
  bool operator==(const ZeroPageAllocator<U>&) const { return true; }
  template <class U>
  bool operator!=(const ZeroPageAllocator<U>&) const { return false; }
};

// Integer voxel coordinates packed in 64 bits (21 bits an axis, +-1e6 voxels).
inline uint64_t voxel_key_of(int64_t ix, int64_t iy, int64_t iz) {
  ix += 1 << 20, iy += 1 << 20, iz += 1 << 20;
  return (static_cast<uint64_t>(ix & 0x1FFFFF) << 42) | (static_cast<uint64_t>(iy & 0x1FFFFF) << 21) |
         static_cast<uint64_t>(iz & 0x1FFFFF);
}

// The key of the voxel holding p.
inline uint64_t voxel_key(const Eigen::Vector3f& p, float inv_voxel) {
  return voxel_key_of(floor_to_int(p.x() * inv_voxel), floor_to_int(p.y() * inv_voxel), floor_to_int(p.z() * inv_voxel));
}

// The voxel coordinate along one axis of x + d * step, for d = -n..n (out[d + n]): the keys
// of the (2n + 1)^3 block voxel_key(p + Vector3f(dx, dy, dz) * step) visits, the same
// float operations an axis, from 3 (2n + 1) floors instead of 3 (2n + 1)^3.
template <int n>
inline void voxel_coords_around(float x, float step, float inv_voxel, int64_t (&out)[2 * n + 1]) {
  for (int d = -n; d <= n; ++d) out[d + n] = floor_to_int((x + static_cast<float>(d) * step) * inv_voxel);
}

// One point a voxel: the centroid of the points that fell in it. The order of the output
// depends only on the input's order (downstream fits are reproducible to the last digit).
Cloud voxel_downsample(const Cloud& points, double voxel_m);

// Every other voxel of a cloud downsampled to voxel_m (one point a voxel), as the black
// cells of a 3D checkerboard: the points whose voxel coordinates sum to an even number.
// Unlike every other point in the cloud's order, which follows the map's chunks and scans,
// it spreads the kept points evenly over every surface (about voxel_m * sqrt 2 apart on a
// plane). The order of the input is kept. Non-finite points, and points beyond the voxel
// keys' range (voxel_key_of: +-2^20 voxels), are dropped. Throws std::invalid_argument for
// voxel_m not > 0.
Cloud thin_checkerboard(const Cloud& points, double voxel_m);

// A robot's map: keyframe scans accumulated into a voxel map (centroid a voxel).
// Memory is one entry an occupied voxel, whatever the number of scans.
class VoxelMap {
 public:
  explicit VoxelMap(double voxel_m = 0.1);
  double voxel_size() const { return voxel_; }
  size_t size() const { return size_; }

  // Sizes the voxel index for `voxels` occupied voxels: a map loaded from many scans then
  // skips the rehashes of its growth. The map's contents do not depend on it.
  void reserve(size_t voxels) { grow(voxels); }
  // Voxels the index holds before it grows (it is kept at most half full).
  size_t capacity() const { return table_.size() / 2; }

  // Adds points already expressed in the map frame.
  void insert(const Cloud& points_map);
  // Adds a sensor-frame scan at pose T_map_sensor.
  void insert(const Cloud& scan, const Pose& T_map_sensor);

  // A scan moved into the map frame with its voxel keys: the part of an insertion that does
  // not touch the map, so that loaders run it on several threads (prepare() is const and
  // thread-safe) and keep only the index updates serial.
  struct Prepared {
    Cloud points;                // map frame, finite points only
    std::vector<uint64_t> keys;  // voxel_key of each point at the preparing map's voxel size
    float inv_voxel = 0.0f;      // that voxel size: insert() refuses another map's
  };
  Prepared prepare(const Cloud& scan, const Pose& T_map_sensor) const;
  void insert(const Prepared& scan);

  Cloud points() const;
  // The paper's sphere S: every map point within r of center.
  Cloud sphere(const Eigen::Vector3d& center, double r) const;
  // voxel_downsample(sphere(center, r), voxel_m), the same points in the same order,
  // without holding the sphere: the merge's 25 m spheres are 300-450k map points, and
  // their copies cost more than the downsampling itself.
  Cloud downsampled_sphere(const Eigen::Vector3d& center, double r, double voxel_m) const;
  // Whether a map point lies within `radius` of p (radius up to a few voxels: it visits
  // the voxels of the cube around p).
  bool occupied_near(const Eigen::Vector3f& p, float radius) const;

 private:
  struct Cell { Eigen::Vector3f sum = Eigen::Vector3f::Zero(); uint32_t n = 0; };
  // Cells are stored by coarse chunk, contiguous: a sphere visits only the chunks it
  // touches, so cutting it costs O(sphere), not O(map), on maps of millions of points.
  struct Chunk { std::vector<Cell> cells; };
  // The voxel index: open addressing with linear probing over a power-of-two table, at most
  // half full, from the voxel key to its chunk and cell. Loading a map is one probe a point
  // (millions a map): a node-based std::unordered_map cost a dependent cache miss for the
  // node on top of the cell's, and rehashing; here the slot and the cell are prefetched
  // (bench/bench_load BM_InsertLegacy vs BM_InsertVoxelMap).
  // `chunk` is the chunk id + 1, 0 for an empty slot: a new table is all zero bytes.
  struct Entry { uint64_t key = 0; uint32_t chunk = kEmpty; uint32_t cell = 0; };
  static constexpr uint32_t kEmpty = 0;
  static constexpr float kChunkM = 4.0f;
  double voxel_;
  float inv_voxel_;
  size_t size_ = 0;
  std::vector<Entry, ZeroPageAllocator<Entry>> table_;  // voxel key -> chunk + 1, cell
  std::vector<Chunk> chunks_;                         // by chunk id
  std::unordered_map<uint64_t, uint32_t> chunk_ids_;  // chunk key -> chunk id
  // Calls visit(chunk) on every chunk that may hold a point within r of center.
  template <class Visit>
  void for_each_chunk_near(const Eigen::Vector3d& center, double r, Visit&& visit) const;
  // Calls visit(points, n) on the points of the sphere, chunk by chunk, in sphere()'s order.
  template <class Visit>
  void for_each_in_sphere(const Eigen::Vector3d& center, double r, Visit&& visit) const;
  // Adds n map-frame points (non-finite ones skipped), keys computed on the fly: insert(Cloud)
  // without a Prepared copy of the points.
  void insert_points(const Eigen::Vector3f* points, size_t n);
  // The index update of an insertion: points and their keys at this map's voxel size.
  void insert_keyed(const Eigen::Vector3f* points, const uint64_t* keys, size_t n);
  size_t slot_of(uint64_t key) const;
  const Cell* find(uint64_t key) const;
  void grow(size_t min_size);
};

}  // namespace frame
