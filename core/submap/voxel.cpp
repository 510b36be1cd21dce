#include "core/submap/voxel.hpp"

#include <algorithm>
#include <cstdint>
#include <stdexcept>

#include <sys/mman.h>

namespace frame {

namespace {

constexpr size_t kMinTable = 1024;

// Fibonacci hashing: the voxel key's fields are small integers in fixed bit ranges, which a
// multiplication spreads over the top bits; the slot is taken from those.
inline size_t hash_slot(uint64_t key, size_t table_size) {
  const int bits = __builtin_ctzll(static_cast<unsigned long long>(table_size));  // a power of two
  return static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> (64 - bits));
}

// Points are looked up this far ahead of their insertion (their table slot, then at half
// the distance their cell): both are in cache when the point is added. A map's table is
// tens of MB, so an access not prefetched is a cache miss.
constexpr size_t kPrefetch = 16;

constexpr size_t kSmallPageBytes = 4096;
constexpr size_t kHugePageBytes = size_t{2} << 20;  // x86-64's transparent huge page
size_t whole_small_pages(size_t bytes) { return (bytes + kSmallPageBytes - 1) / kSmallPageBytes * kSmallPageBytes; }

}  // namespace

void* allocate_zeroed_table(size_t bytes) {
  if (bytes < kHugePageTableBytes) {
    if (void* p = std::calloc(bytes, 1)) return p;
    throw std::bad_alloc();
  }
  // Mapped one huge page longer and trimmed to a 2 MB boundary, so that the kernel can back
  // the whole block with huge pages. The advice may be refused (huge pages off): the pages
  // are zero and the table works either way.
  const size_t len = whole_small_pages(bytes);
  void* raw = ::mmap(nullptr, len + kHugePageBytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (raw == MAP_FAILED) throw std::bad_alloc();
  char* const begin = static_cast<char*>(raw);
  char* const end = begin + len + kHugePageBytes;
  char* const p = reinterpret_cast<char*>((reinterpret_cast<uintptr_t>(begin) + kHugePageBytes - 1) & ~(uintptr_t{kHugePageBytes} - 1));
  if (p > begin) ::munmap(begin, static_cast<size_t>(p - begin));
  if (end > p + len) ::munmap(p + len, static_cast<size_t>(end - (p + len)));
  ::madvise(p, len, MADV_HUGEPAGE);
  return p;
}

void free_zeroed_table(void* p, size_t bytes) {
  if (!p) return;
  if (bytes < kHugePageTableBytes) std::free(p);
  else ::munmap(p, whole_small_pages(bytes));
}

Cloud voxel_downsample(const Cloud& points, double voxel_m) {
  if (voxel_m <= 0.0) return points;
  VoxelMap grid(voxel_m);
  grid.insert(points);
  return grid.points();
}

Cloud thin_checkerboard(const Cloud& points, double voxel_m) {
  if (!(voxel_m > 0.0) || !std::isfinite(voxel_m)) throw std::invalid_argument("thin_checkerboard: voxel size must be > 0");
  const float inv = static_cast<float>(1.0 / voxel_m);
  constexpr float kMaxVoxels = static_cast<float>(1 << 20);  // voxel_key_of's range an axis
  Cloud out;
  out.reserve(points.size() / 2 + 1);
  for (const Eigen::Vector3f& p : points) {
    const Eigen::Vector3f v = p * inv;
    if (!(v.cwiseAbs().maxCoeff() < kMaxVoxels)) continue;  // also false for NaN
    if (((floor_to_int(v.x()) + floor_to_int(v.y()) + floor_to_int(v.z())) & 1) == 0) out.push_back(p);
  }
  return out;
}

VoxelMap::VoxelMap(double voxel_m) : voxel_(voxel_m), inv_voxel_(static_cast<float>(1.0 / voxel_m)) {
  if (!(voxel_m > 0.0)) throw std::invalid_argument("VoxelMap: voxel size must be > 0");
}

size_t VoxelMap::slot_of(uint64_t key) const {
  const size_t mask = table_.size() - 1;
  size_t i = hash_slot(key, table_.size());
  while (table_[i].chunk != kEmpty && table_[i].key != key) i = (i + 1) & mask;
  return i;
}

const VoxelMap::Cell* VoxelMap::find(uint64_t key) const {
  if (table_.empty()) return nullptr;
  const Entry& e = table_[slot_of(key)];
  return e.chunk == kEmpty ? nullptr : &chunks_[e.chunk - 1].cells[e.cell];
}

void VoxelMap::grow(size_t min_size) {
  size_t cap = std::max(kMinTable, table_.size());
  while (cap < 2 * min_size) cap *= 2;
  if (cap == table_.size()) return;
  decltype(table_) old(cap);
  old.swap(table_);
  for (const Entry& e : old)
    if (e.chunk != kEmpty) table_[slot_of(e.key)] = e;
}

VoxelMap::Prepared VoxelMap::prepare(const Cloud& scan, const Pose& T_map_sensor) const {
  const Eigen::Matrix3f R = T_map_sensor.linear().cast<float>();
  const Eigen::Vector3f t = T_map_sensor.translation().cast<float>();
  Prepared out;
  out.inv_voxel = inv_voxel_;
  out.points.reserve(scan.size());
  out.keys.reserve(scan.size());
  for (const auto& p : scan) {
    const Eigen::Vector3f q = R * p + t;
    if (!q.allFinite()) continue;
    out.points.push_back(q);
    out.keys.push_back(voxel_key(q, inv_voxel_));
  }
  return out;
}

void VoxelMap::insert(const Cloud& points_map) { insert_points(points_map.data(), points_map.size()); }

void VoxelMap::insert(const Cloud& scan, const Pose& T_map_sensor) { insert(prepare(scan, T_map_sensor)); }

void VoxelMap::insert(const Prepared& scan) {
  if (scan.keys.size() != scan.points.size()) throw std::invalid_argument("VoxelMap::insert: keys and points differ in size");
  if (scan.inv_voxel != inv_voxel_) throw std::invalid_argument("VoxelMap::insert: scan prepared for another voxel size");
  insert_keyed(scan.points.data(), scan.keys.data(), scan.points.size());
}

void VoxelMap::insert_points(const Eigen::Vector3f* points, size_t n) {
  // Keys a block at a time: the look-ahead of insert_keyed() needs them before the points
  // are added, and a block stays in L1 where a key array of the whole cloud would not.
  constexpr size_t kBlock = 1024;
  Eigen::Vector3f block_points[kBlock];
  uint64_t block_keys[kBlock];
  size_t m = 0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = points[i];
    if (!p.allFinite()) continue;
    block_points[m] = p;
    block_keys[m] = voxel_key(p, inv_voxel_);
    if (++m == kBlock) insert_keyed(block_points, block_keys, m), m = 0;
  }
  if (m > 0) insert_keyed(block_points, block_keys, m);
}

void VoxelMap::insert_keyed(const Eigen::Vector3f* pts, const uint64_t* keys, size_t n) {
  constexpr float inv_chunk = 1.0f / kChunkM;
  grow(size_ + 1);
  // Consecutive points of a scan mostly fall in the same chunk: its lookup is cached.
  uint64_t last_chunk_key = 0;
  constexpr uint32_t kNone = UINT32_MAX;
  uint32_t last_chunk = kNone;
  for (size_t i = 0; i < n; ++i) {
    if (i + kPrefetch < n) __builtin_prefetch(&table_[hash_slot(keys[i + kPrefetch], table_.size())]);
    if (i + kPrefetch / 2 < n) {
      const Entry& ahead = table_[hash_slot(keys[i + kPrefetch / 2], table_.size())];
      if (ahead.chunk != kEmpty) __builtin_prefetch(chunks_[ahead.chunk - 1].cells.data() + ahead.cell);
    }
    if (2 * (size_ + 1) > table_.size()) grow(size_ + 1);
    Entry& e = table_[slot_of(keys[i])];
    if (e.chunk == kEmpty) {
      const uint64_t ck = voxel_key(pts[i], inv_chunk);
      if (last_chunk == kNone || ck != last_chunk_key) {
        const auto [it, added] = chunk_ids_.try_emplace(ck, static_cast<uint32_t>(chunks_.size()));
        if (added) chunks_.emplace_back();
        last_chunk = it->second, last_chunk_key = ck;
      }
      std::vector<Cell>& cells = chunks_[last_chunk].cells;
      e = {keys[i], last_chunk + 1, static_cast<uint32_t>(cells.size())};
      cells.emplace_back();
      ++size_;
    }
    Cell& c = chunks_[e.chunk - 1].cells[e.cell];
    c.sum += pts[i];
    ++c.n;
  }
}

Cloud VoxelMap::points() const {
  Cloud out;
  out.reserve(size_);
  // Chunk by chunk: neighbouring points stay together (the k-d trees and samplers downstream
  // see a spatially coherent order).
  for (const auto& [key, id] : chunk_ids_)
    for (const Cell& c : chunks_[id].cells) out.emplace_back(c.sum / static_cast<float>(c.n));
  return out;
}

template <class Visit>
void VoxelMap::for_each_chunk_near(const Eigen::Vector3d& center, double r, Visit&& visit) const {
  const Eigen::Vector3f c = center.cast<float>();
  // A centroid lies in its voxel, which may poke one voxel out of its chunk's cube.
  const float reach = static_cast<float>(r + voxel_);
  const int n = static_cast<int>(std::ceil(reach / kChunkM)) + 1;
  constexpr float inv_chunk = 1.0f / kChunkM;
  const Eigen::Vector3f base = (c * inv_chunk).array().floor().matrix() * kChunkM;
  for (int dx = -n; dx <= n; ++dx)
    for (int dy = -n; dy <= n; ++dy)
      for (int dz = -n; dz <= n; ++dz) {
        const Eigen::Vector3f lo = base + kChunkM * Eigen::Vector3f(dx, dy, dz);
        // Distance from the centre to the chunk's cube, padded by one voxel.
        const Eigen::Vector3f d = (lo - c).cwiseMax(c - lo - Eigen::Vector3f::Constant(kChunkM)).cwiseMax(0.0f);
        if (d.norm() > reach) continue;
        const auto chunk = chunk_ids_.find(voxel_key(lo + Eigen::Vector3f::Constant(0.5f * kChunkM), inv_chunk));
        if (chunk != chunk_ids_.end()) visit(chunks_[chunk->second]);
      }
}

template <class Visit>
void VoxelMap::for_each_in_sphere(const Eigen::Vector3d& center, double r, Visit&& visit) const {
  const Eigen::Vector3f c = center.cast<float>();
  const float r2 = static_cast<float>(r * r);
  Cloud in_chunk;  // reused: one chunk's points at a time
  for_each_chunk_near(center, r, [&](const Chunk& chunk) {
    in_chunk.clear();
    for (const Cell& cell : chunk.cells) {
      const Eigen::Vector3f p = cell.sum / static_cast<float>(cell.n);
      if ((p - c).squaredNorm() <= r2) in_chunk.push_back(p);
    }
    if (!in_chunk.empty()) visit(in_chunk.data(), in_chunk.size());
  });
}

Cloud VoxelMap::sphere(const Eigen::Vector3d& center, double r) const {
  // Reserved for every point of the chunks it touches (a bound, counted from the chunks
  // alone): a 25 m sphere is 300-450k points, and growing the cloud by doubling copied and
  // faulted in its pages about twice.
  size_t bound = 0;
  for_each_chunk_near(center, r, [&](const Chunk& chunk) { bound += chunk.cells.size(); });
  Cloud out;
  out.reserve(bound);
  for_each_in_sphere(center, r, [&](const Eigen::Vector3f* p, size_t n) { out.insert(out.end(), p, p + n); });
  return out;
}

Cloud VoxelMap::downsampled_sphere(const Eigen::Vector3d& center, double r, double voxel_m) const {
  if (voxel_m <= 0.0) return sphere(center, r);
  VoxelMap grid(voxel_m);
  for_each_in_sphere(center, r, [&](const Eigen::Vector3f* p, size_t n) { grid.insert_points(p, n); });
  return grid.points();
}

bool VoxelMap::occupied_near(const Eigen::Vector3f& p, float radius) const {
  const int n = static_cast<int>(std::ceil(radius * inv_voxel_));
  const float r2 = radius * radius;
  for (int dx = -n; dx <= n; ++dx)
    for (int dy = -n; dy <= n; ++dy)
      for (int dz = -n; dz <= n; ++dz) {
        const Eigen::Vector3f q = p + Eigen::Vector3f(dx, dy, dz) * static_cast<float>(voxel_);
        const Cell* cell = find(voxel_key(q, inv_voxel_));
        if (!cell) continue;
        if ((cell->sum / static_cast<float>(cell->n) - p).squaredNorm() <= r2) return true;
      }
  return false;
}

}  // namespace frame
