#include "core/registration/occupancy_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace frame {

namespace {

// The 26 neighbours of a voxel as offsets into a grid of the given dims.
std::vector<int64_t> neighbour_offsets(const Eigen::Vector3i& dims) {
  std::vector<int64_t> offsets;
  for (int dz = -1; dz <= 1; ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx)
        if (dx || dy || dz) offsets.push_back((static_cast<int64_t>(dz) * dims.y() + dy) * dims.x() + dx);
  return offsets;
}

// Marks kFree every empty voxel of the known region.
void mark_free(OccupancyGrid& g, const Cloud& points, const KnownRegion& known) {
  const float support_m = known.support_m;
  const float inv = 1.0f / support_m;
  const Eigen::Vector3f corner = g.origin - Eigen::Vector3f::Constant(support_m);
  const Eigen::Vector3f extent = g.dims.cast<float>() * g.voxel + Eigen::Vector3f::Constant(2 * support_m);
  const Eigen::Vector3i cd = (extent * inv).array().ceil().cast<int>() + 1;
  std::vector<uint8_t> block(static_cast<size_t>(cd.x()) * cd.y() * cd.z(), 0);
  auto bindex = [&](const Eigen::Vector3i& c) { return (static_cast<int64_t>(c.z()) * cd.y() + c.y()) * cd.x() + c.x(); };
  for (const auto& p : points) {
    const Eigen::Vector3i c = ((p - corner) * inv).array().floor().cast<int>();
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const Eigen::Vector3i n = (c + Eigen::Vector3i(dx, dy, dz)).cwiseMax(0).cwiseMin(cd - Eigen::Vector3i::Ones());
          block[bindex(n)] = 1;
        }
  }
  // Block coordinate of every voxel row, column and layer, computed once per axis.
  std::vector<int> bx(g.dims.x()), by(g.dims.y()), bz(g.dims.z());
  auto block_of = [&](int i, int axis) {
    const float centre = g.origin[axis] + (static_cast<float>(i) + 0.5f) * g.voxel;
    return std::clamp(static_cast<int>(std::floor((centre - corner[axis]) * inv)), 0, cd[axis] - 1);
  };
  for (int i = 0; i < g.dims.x(); ++i) bx[i] = block_of(i, 0);
  for (int i = 0; i < g.dims.y(); ++i) by[i] = block_of(i, 1);
  for (int i = 0; i < g.dims.z(); ++i) bz[i] = block_of(i, 2);
  const bool bounded = known.known_r > 0.0f;
  const float r2 = known.known_r * known.known_r;
  for (int z = 0; z < g.dims.z(); ++z)
    for (int y = 0; y < g.dims.y(); ++y) {
      int8_t* row = &g.cells[g.index(0, y, z)];
      const uint8_t* brow = &block[(static_cast<int64_t>(bz[z]) * cd.y() + by[y]) * cd.x()];
      // The part of the row inside the sphere: |x - cx| <= sqrt(r^2 - dy^2 - dz^2).
      int x0 = 0, x1 = g.dims.x();
      if (bounded) {
        const float dy = g.origin.y() + (y + 0.5f) * g.voxel - known.center.y();
        const float dz = g.origin.z() + (z + 0.5f) * g.voxel - known.center.z();
        const float rest = r2 - dy * dy - dz * dz;
        if (rest < 0.0f) continue;
        const float half = std::sqrt(rest);
        x0 = std::max(0, static_cast<int>(std::ceil((known.center.x() - half - g.origin.x()) * g.inv_voxel - 0.5f)));
        x1 = std::min(g.dims.x(), static_cast<int>(std::floor((known.center.x() + half - g.origin.x()) * g.inv_voxel - 0.5f)) + 1);
      }
      for (int x = x0; x < x1; ++x)
        if (row[x] == kUnknown && brow[bx[x]]) row[x] = kFree;
    }
}

}  // namespace

OccupancyGrid build_occupancy(const Cloud& points, float voxel, const Eigen::Vector3i& pad_cells,
                              const KnownRegion& known, int64_t max_cells) {
  OccupancyGrid g;
  g.voxel = voxel;
  g.inv_voxel = 1.0f / voxel;
  if (points.empty()) return g;
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
  Eigen::Vector3f hi = -lo;
  for (const auto& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  // At least one voxel of padding, so that the near ring never leaves the grid.
  const Eigen::Vector3i pad = pad_cells.cwiseMax(1);
  g.origin = lo - pad.cast<float>() * voxel;
  const Eigen::Vector3i dims =
      ((hi - lo) * g.inv_voxel).array().floor().cast<int>() + 1 + 2 * pad.array();
  if (static_cast<int64_t>(dims.x()) * dims.y() * dims.z() > max_cells) return g;
  g.dims = dims;
  g.cells.assign(static_cast<size_t>(dims.x()) * dims.y() * dims.z(), kUnknown);
  std::vector<int64_t> occupied;
  occupied.reserve(points.size());
  for (const auto& p : points) {
    const Eigen::Vector3i c = g.cell_of(p).cwiseMax(pad).cwiseMin(dims - pad - Eigen::Vector3i::Ones());
    const int64_t i = g.index(c.x(), c.y(), c.z());
    if (g.cells[i] != kOccupied) occupied.push_back(i);
    g.cells[i] = kOccupied;
  }
  // The near ring, only around occupied voxels: a surface fills a few per cent of its box.
  const std::vector<int64_t> offsets = neighbour_offsets(dims);
  for (const int64_t i : occupied)
    for (const int64_t o : offsets)
      if (g.cells[i + o] == kUnknown) g.cells[i + o] = kNear;
  if (known.support_m > 0.0f) mark_free(g, points, known);
  return g;
}

}  // namespace frame
