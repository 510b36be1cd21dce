#include "core/registration/coarse.hpp"

#include "core/common/thread_policy.hpp"
#include "core/registration/occupancy_grid.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>

namespace frame {

namespace {

constexpr int64_t kMaxGridCells = int64_t{1} << 26;  // 64 MB a level: far above a sphere's
constexpr int kRefineHalfWindow = 2;   // finer levels search +-2 of their voxels around a peak
constexpr int kSuppressCells = 2;      // coarse peaks closer than this are one peak
constexpr size_t kMinSample = 100;
constexpr double kDistinctM = 1.0;     // second_score: farther than this from the winner
// Floors and ceilings land on the target's floors and ceilings whatever the x-y shift: they
// fix z but add, for every x-y hypothesis, a count that grows with how much the two spheres'
// floors overlap, which drags the search back towards T0. They get at most this share of a
// sample; the rest are points on walls and objects, which do tell x and y.
constexpr double kMaxHorizontalShare = 0.2;
constexpr int kMinLayerNeighbours = 4;  // of 8, for a point to be on a horizontal surface
// A hypothesis is ranked by its grid sum per sample point in the target's known region (so
// that more overlap is not by itself better), but never divided by fewer than this share of
// the sample (so that a sliver of overlap that happens to hit is not the best).
constexpr double kMinKnownShare = 0.3;

// A hypothesis is T_init, then a turn by yaw about the z axis through `pivot` (the source's
// centroid in the target frame), then a translation t. Turning about the centroid keeps the
// yaw and the translation nearly independent.
struct Hypothesis {
  double yaw = 0.0;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double rank = -std::numeric_limits<double>::infinity();  // at the last level scored
};

struct Search {
  CoarseConfig config;
  KnownRegion known;            // support_m and the target sphere (shrunk per level)
  const Cloud* target = nullptr;  // the target points the source can reach
  // The prepared target, whose whole-cloud grids are this search's when `target` holds
  // every one of its points; nullptr when the crop dropped some.
  CoarseTarget* whole = nullptr;
  int grids_reused = 0;
  Cloud placed;                 // source after T_init (target frame), finite points only
  Cloud horizontal, other;      // placed, split by split_horizontal
  Eigen::Vector3f pivot = Eigen::Vector3f::Zero();
  int threads = 1;
  int hypotheses = 0;
};

// Per-shift sums of one window: grid values, and how many points landed in known voxels.
// 16 bits are enough (|sum| <= 2 * sample size, which sample_size() caps) and let the adds
// run twice as wide as 32.
struct WindowScores {
  std::vector<int16_t> value;
  std::vector<int16_t> known;
};
constexpr size_t kMaxSample = 16000;  // 2 * kMaxSample < 32767

Pose pose_of(const Hypothesis& h, const Eigen::Vector3d& pivot, const Pose& T_init) {
  Pose D = Pose::Identity();
  D.linear() = Rz(h.yaw);
  D.translation() = pivot + h.t - D.linear() * pivot;
  return D * T_init;
}

float level_voxel(const CoarseConfig& c, int level) {
  return static_cast<float>(c.voxel_m / std::ldexp(1.0, level));
}

// Every n-th point: the clouds are voxel-downsampled, so a stride is an even spatial sample.
Cloud stride_sample(const Cloud& points, size_t n) {
  if (points.size() <= n) return points;
  Cloud out;
  out.reserve(n);
  const double step = static_cast<double>(points.size()) / static_cast<double>(n);
  for (size_t i = 0; i < n; ++i) out.push_back(points[static_cast<size_t>(i * step)]);
  return out;
}

// Splits the source into points on horizontal surfaces (floors, ceilings) and the rest, from
// the source's own occupancy at voxel v: a horizontal-surface point has its voxel's layer
// around it occupied and the voxels straight above and below empty.
void split_horizontal(const Cloud& points, float v, Cloud& horizontal, Cloud& other) {
  const OccupancyGrid g = build_occupancy(points, v, Eigen::Vector3i::Ones(), KnownRegion(), kMaxGridCells);
  if (g.cells.empty()) {
    other = points;
    return;
  }
  const int64_t up = static_cast<int64_t>(g.dims.x()) * g.dims.y();
  for (const auto& p : points) {
    const Eigen::Vector3i c = g.cell_of(p);
    const int64_t i = g.index(c.x(), c.y(), c.z());
    int layer = 0;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) layer += g.cells[i + dy * g.dims.x() + dx] == kOccupied;
    const bool column = g.cells[i + up] == kOccupied || g.cells[i - up] == kOccupied;
    (layer >= kMinLayerNeighbours + 1 && !column ? horizontal : other).push_back(p);
  }
}

// n points: walls and objects first, horizontal surfaces at most kMaxHorizontalShare.
Cloud sample_of(const Search& s, size_t n) {
  const size_t n_h = std::min(s.horizontal.size(), static_cast<size_t>(kMaxHorizontalShare * n));
  Cloud sample = stride_sample(s.other, n - n_h);
  const Cloud h = stride_sample(s.horizontal, n - sample.size());
  sample.insert(sample.end(), h.begin(), h.end());
  return sample;
}

void place(const Cloud& sample, const Eigen::Vector3f& pivot, double yaw, const Eigen::Vector3d& t,
           Cloud& out) {
  const Eigen::Matrix3f R = Rz(yaw).cast<float>();
  const Eigen::Vector3f offset = pivot + t.cast<float>() - R * pivot;
  out.resize(sample.size());
  for (size_t i = 0; i < sample.size(); ++i) out[i] = R * sample[i] + offset;
}

// For every shift in [-w, w]^3 (x fastest): the sum over points of the grid value at
// cell(p) + shift, and the number of those cells that are known. A point's x-run of shifts is
// a contiguous run of grid bytes, so the inner loop is a vectorisable add. A point whose
// window leaves the grid is skipped: the grid is padded by 2w + 1, so such a point cannot
// reach a known cell anyway.
// Most of the offset search's time is these adds: built for AVX2 as well as the baseline
// target (the build does not assume the CPU), chosen at load time; the sums are the same.
__attribute__((target_clones("avx2", "default")))
void score_window(const OccupancyGrid& g, const Cloud& pts, const Eigen::Vector3i& w, WindowScores& out) {
  const int nx = 2 * w.x() + 1, ny = 2 * w.y() + 1, nz = 2 * w.z() + 1;
  const size_t n = static_cast<size_t>(nx) * ny * nz;
  out.value.assign(n, 0);
  out.known.assign(n, 0);
  for (const auto& p : pts) {
    const Eigen::Vector3i lo = g.cell_of(p) - w;
    if ((lo.array() < 0).any() || ((lo.array() + 2 * w.array()) >= g.dims.array()).any()) continue;
    for (int dz = 0; dz < nz; ++dz)
      for (int dy = 0; dy < ny; ++dy) {
        const int8_t* row = &g.cells[g.index(lo.x(), lo.y() + dy, lo.z() + dz)];
        const size_t at = (static_cast<size_t>(dz) * ny + dy) * nx;
        int16_t* value = &out.value[at];
        int16_t* known = &out.known[at];
        for (int dx = 0; dx < nx; ++dx) {
          value[dx] = static_cast<int16_t>(value[dx] + row[dx]);
          known[dx] = static_cast<int16_t>(known[dx] + (row[dx] != kUnknown));
        }
      }
  }
}

double rank_of(const WindowScores& ws, size_t i, size_t sample_size) {
  const double floor_n = kMinKnownShare * static_cast<double>(sample_size);
  return ws.value[i] / std::max(floor_n, static_cast<double>(ws.known[i]));
}

Eigen::Vector3i shift_of(size_t index, const Eigen::Vector3i& w) {
  const int nx = 2 * w.x() + 1, ny = 2 * w.y() + 1;
  const int x = static_cast<int>(index % nx), y = static_cast<int>((index / nx) % ny),
            z = static_cast<int>(index / (static_cast<size_t>(nx) * ny));
  return Eigen::Vector3i(x, y, z) - w;
}

// The target points the source can reach: its bounding box grown by the search and by what
// the largest yaw moves its farthest point.
Cloud crop_reachable(const Cloud& target, const Cloud& placed, const Eigen::Vector3f& pivot,
                     const CoarseConfig& c) {
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
  Eigen::Vector3f hi = -lo;
  float radius = 0.0f;
  for (const auto& p : placed) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
    radius = std::max(radius, (p - pivot).head<2>().norm());
  }
  const float turn = radius * static_cast<float>(2.0 * std::sin(c.yaw_search_deg * M_PI / 360.0));
  const float m = static_cast<float>(c.voxel_m) + turn;
  const Eigen::Vector3f grow(static_cast<float>(c.search_xy_m) + m, static_cast<float>(c.search_xy_m) + m,
                             static_cast<float>(c.search_z_m) + m);
  lo -= grow;
  hi += grow;
  Cloud out;
  out.reserve(target.size());
  for (const auto& p : target)
    if (p.allFinite() && (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all())
      out.push_back(p);
  return out;
}

// The target sphere when the caller does not give it: the bounding box's centre and the
// farthest point from it. It covers the whole cloud, and more where floors and ceilings cut
// the sphere.
SphereRegion bounding_sphere(const Cloud& target) {
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
  Eigen::Vector3f hi = -lo;
  for (const auto& p : target) {
    if (!p.allFinite()) continue;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  SphereRegion sr;
  sr.center = (0.5f * (lo + hi)).cast<double>();
  for (const auto& p : target)
    if (p.allFinite()) sr.r = std::max(sr.r, (p.cast<double>() - sr.center).norm());
  return sr;
}

// The grid of a level of voxel v and window w: the known sphere is shrunk by a voxel, since
// the target's boundary voxels are only partly inside it.
OccupancyGrid build_level_grid(const Search& s, float v, const Eigen::Vector3i& w) {
  KnownRegion k = s.known;
  if (k.known_r > 0.0f) k.known_r = std::max(v, k.known_r - v);
  return build_occupancy(*s.target, v, 2 * w + Eigen::Vector3i::Ones(), k, kMaxGridCells);
}

// The same grid, from the prepared target when the search reaches all of it (the grid is a
// function of the points, v, w and the known region alone, and the last two are the
// target's); else built into `own`.
const OccupancyGrid& level_grid(Search& s, float v, const Eigen::Vector3i& w, OccupancyGrid& own) {
  if (!s.whole) return own = build_level_grid(s, v, w);
  for (const CoarseTarget::Level& l : s.whole->grids)
    if (l.voxel == v && l.window == w) {
      ++s.grids_reused;
      return l.grid;
    }
  s.whole->grids.push_back({v, w, build_level_grid(s, v, w)});
  return s.whole->grids.back().grid;
}

// Coarsest level: every yaw step and every translation in the window; returns the best few
// well-separated peaks (best yaw each).
std::vector<Hypothesis> coarse_peaks(Search& s, const Cloud& sample) {
  const CoarseConfig& c = s.config;
  const float v = level_voxel(c, 0);
  const int wxy = static_cast<int>(std::ceil(c.search_xy_m / v));
  const Eigen::Vector3i w(wxy, wxy, static_cast<int>(std::ceil(c.search_z_m / v)));
  OccupancyGrid own;
  const OccupancyGrid& g = level_grid(s, v, w, own);
  if (g.cells.empty()) return {};
  const int n_yaw = std::max(0, static_cast<int>(std::lround(c.yaw_search_deg / c.yaw_step_deg)));
  const int yaws = 2 * n_yaw + 1;
  const double step = c.yaw_step_deg * M_PI / 180.0;

  std::vector<std::vector<double>> rank(yaws);
#pragma omp parallel num_threads(s.threads)
  {
    Cloud placed;
    WindowScores ws;
#pragma omp for schedule(dynamic)
    for (int k = 0; k < yaws; ++k) {
      place(sample, s.pivot, (k - n_yaw) * step, Eigen::Vector3d::Zero(), placed);
      score_window(g, placed, w, ws);
      rank[k].resize(ws.value.size());
      for (size_t i = 0; i < ws.value.size(); ++i) rank[k][i] = rank_of(ws, i, sample.size());
    }
  }
  const size_t n_shift = rank[0].size();
  s.hypotheses += static_cast<int>(n_shift) * yaws;

  // Best yaw of every shift (ties: the smaller turn), then greedy non-maximum suppression.
  std::vector<double> best(n_shift, -std::numeric_limits<double>::infinity());
  std::vector<int> best_yaw(n_shift, n_yaw);
  for (int k = 0; k < yaws; ++k)
    for (size_t i = 0; i < n_shift; ++i)
      if (rank[k][i] > best[i] ||
          (rank[k][i] == best[i] && std::abs(k - n_yaw) < std::abs(best_yaw[i] - n_yaw))) {
        best[i] = rank[k][i];
        best_yaw[i] = k;
      }
  std::vector<size_t> order(n_shift);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return best[a] > best[b]; });
  std::vector<Hypothesis> peaks;
  std::vector<Eigen::Vector3i> taken;
  for (const size_t i : order) {
    if (static_cast<int>(peaks.size()) >= c.candidates) break;
    const Eigen::Vector3i sh = shift_of(i, w);
    bool near = false;
    for (const auto& o : taken) near = near || (sh - o).cwiseAbs().maxCoeff() <= kSuppressCells;
    if (near) continue;
    taken.push_back(sh);
    Hypothesis h;
    h.yaw = (best_yaw[i] - n_yaw) * step;
    h.t = (sh.cast<float>() * v).cast<double>();
    h.rank = best[i];
    peaks.push_back(h);
  }
  return peaks;
}

// One finer level: each hypothesis searches +-2 voxels and its yaw +-1 (halved) step, on
// grid g of that level.
void refine(Search& s, const OccupancyGrid& g, const Cloud& sample, int level, std::vector<Hypothesis>& hyps) {
  const float v = level_voxel(s.config, level);
  const double step = s.config.yaw_step_deg * M_PI / 180.0 / std::ldexp(1.0, level);
  const Eigen::Vector3i w = Eigen::Vector3i::Constant(kRefineHalfWindow);
  if (g.cells.empty()) return;
  const int n = static_cast<int>(hyps.size());
  std::vector<Hypothesis> trial(static_cast<size_t>(n) * 3);
#pragma omp parallel num_threads(s.threads)
  {
    Cloud placed;
    WindowScores ws;
#pragma omp for schedule(dynamic)
    for (int task = 0; task < 3 * n; ++task) {
      const Hypothesis& h = hyps[task / 3];
      Hypothesis t = h;
      t.yaw = h.yaw + (task % 3 - 1) * step;
      place(sample, s.pivot, t.yaw, h.t, placed);
      score_window(g, placed, w, ws);
      size_t best = 0;
      for (size_t i = 1; i < ws.value.size(); ++i)
        if (rank_of(ws, i, sample.size()) > rank_of(ws, best, sample.size())) best = i;
      t.t = h.t + (shift_of(best, w).cast<float>() * v).cast<double>();
      t.rank = rank_of(ws, best, sample.size());
      trial[task] = t;
    }
  }
  s.hypotheses += 3 * n * static_cast<int>(std::pow(2 * kRefineHalfWindow + 1, 3));
  for (int k = 0; k < n; ++k) {
    // Ties keep the unturned yaw (task 3k + 1): no evidence for turning.
    const Hypothesis* best = &trial[3 * k + 1];
    for (int j : {0, 2})
      if (trial[3 * k + j].rank > best->rank) best = &trial[3 * k + j];
    hyps[k] = *best;
  }
}

// Fraction of the sample within one voxel of a target point (kNear or kOccupied) when
// placed by h.
double fraction_near(const Search& s, const Cloud& sample, const OccupancyGrid& g, const Hypothesis& h) {
  if (sample.empty() || g.cells.empty()) return 0.0;
  Cloud placed;
  place(sample, s.pivot, h.yaw, h.t, placed);
  size_t hits = 0;
  for (const auto& p : placed) {
    const Eigen::Vector3i cell = g.cell_of(p);
    if (g.inside(cell) && g.cells[g.index(cell.x(), cell.y(), cell.z())] > 0) ++hits;
  }
  return static_cast<double>(hits) / static_cast<double>(sample.size());
}

}  // namespace

CoarseTarget prepare_coarse_target(const Cloud& target, const CoarseConfig& config,
                                   const SphereRegion& target_sphere) {
  CoarseTarget t;
  t.points.reserve(target.size());
  for (const auto& p : target)
    if (p.allFinite()) t.points.push_back(p);
  t.sphere = target_sphere.r > 0.0 ? target_sphere : bounding_sphere(t.points);
  t.config = config;
  t.config.levels = std::max(1, config.levels);
  t.config.candidates = std::max(1, config.candidates);
  return t;
}

CoarseResult estimate_offset(const Cloud& target, const Cloud& source, const Pose& T_init,
                             const CoarseConfig& config, const SphereRegion& target_sphere) {
  CoarseTarget prepared = prepare_coarse_target(target, config, target_sphere);
  return estimate_offset(prepared, source, T_init);
}

CoarseResult estimate_offset(CoarseTarget& target, const Cloud& source, const Pose& T_init) {
  const CoarseConfig& config = target.config;
  CoarseResult out;
  out.T_target_source = T_init;
  Search s;
  s.config = config;
  s.threads = threads_or_default(config.threads);
  const Eigen::Matrix3f R = T_init.linear().cast<float>();
  const Eigen::Vector3f t = T_init.translation().cast<float>();
  s.placed.reserve(source.size());
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& p : source) {
    if (!p.allFinite()) continue;
    s.placed.push_back(R * p + t);
    sum += s.placed.back().cast<double>();
  }
  if (s.placed.empty() || target.points.empty()) return out;
  s.pivot = (sum / static_cast<double>(s.placed.size())).cast<float>();
  const Cloud reachable = crop_reachable(target.points, s.placed, s.pivot, s.config);
  if (reachable.empty()) return out;
  s.target = &reachable;
  // The crop keeps the points' order, so keeping as many is keeping the same cloud.
  if (reachable.size() == target.points.size()) s.whole = &target;
  s.known.support_m = static_cast<float>(config.support_m);
  s.known.center = target.sphere.center.cast<float>();
  s.known.known_r = static_cast<float>(target.sphere.r);

  const int levels = s.config.levels;
  split_horizontal(s.placed, level_voxel(s.config, levels - 1), s.horizontal, s.other);
  auto sample_at = [&](int level) {
    const size_t finest = std::min(kMaxSample, static_cast<size_t>(std::max(config.max_source_points, 1)));
    // The coarsest level scores by far the most hypotheses: a third of the points.
    const size_t n = level == 0 && levels > 1 ? finest / 3 : finest >> (levels - 1 - level);
    return sample_of(s, std::max(kMinSample, n));
  };
  std::vector<Hypothesis> hyps = coarse_peaks(s, sample_at(0));
  out.grids_reused = s.grids_reused;
  if (hyps.empty()) return out;
  OccupancyGrid own;
  const OccupancyGrid* g = nullptr;  // the last level's, kept for the scores
  for (int level = 1; level < levels; ++level) {
    g = &level_grid(s, level_voxel(s.config, level), Eigen::Vector3i::Constant(kRefineHalfWindow), own);
    refine(s, *g, sample_at(level), level, hyps);
  }
  if (levels == 1) g = &level_grid(s, level_voxel(s.config, 0), Eigen::Vector3i::Ones(), own);
  out.grids_reused = s.grids_reused;

  std::stable_sort(hyps.begin(), hyps.end(), [](const Hypothesis& a, const Hypothesis& b) { return a.rank > b.rank; });
  const Hypothesis& best = hyps.front();
  out.T_target_source = pose_of(best, s.pivot.cast<double>(), T_init);
  out.hypotheses = s.hypotheses;

  // Scores on the finest level's grid: near a target point or not.
  const Cloud sample = sample_at(levels - 1);
  out.score = fraction_near(s, sample, *g, best);
  const double yaw_distinct = 2.0 * s.config.yaw_step_deg * M_PI / 180.0;
  for (size_t k = 1; k < hyps.size(); ++k) {
    if ((hyps[k].t - best.t).norm() <= kDistinctM && std::abs(hyps[k].yaw - best.yaw) <= yaw_distinct) continue;
    out.second_score = std::max(out.second_score, fraction_near(s, sample, *g, hyps[k]));
  }
  return out;
}

}  // namespace frame
