// The normal equations of a least-squares problem on SE(3), and their OpenMP reduction:
// the points are cut into fixed chunks, each with its own accumulator; threads take chunks
// as they become free (a thread that the machine's load holds back leaves its share to the
// others instead of making them wait at the barrier), and the accumulators are summed in
// chunk order. The sum depends on the chunks only: the same for every thread count and every
// schedule, with no atomics or critical sections in the loop.
#pragma once

#include "core/common/thread_policy.hpp"
#include "core/registration/se3.hpp"

#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <vector>

namespace frame {

struct LinearSystem {
  Matrix6d H = Matrix6d::Zero();  // J^T M J, (rotation, translation)
  Vector6d b = Vector6d::Zero();  // J^T M r
  double error = 0.0;             // sum of r^T M r (the GICP cost)
  double sq_dist = 0.0;           // sum of |r|^2 (Euclidean, for rmse and fitness)
  size_t inliers = 0;
  size_t searches = 0;            // nearest-neighbour searches that built it
  size_t list_searches = 0;       // of those, scans of a neighbour list instead of the tree

  LinearSystem& operator+=(const LinearSystem& o) {
    H += o.H;
    b += o.b;
    error += o.error;
    sq_dist += o.sq_dist;
    inliers += o.inliers;
    searches += o.searches;
    list_searches += o.list_searches;
    return *this;
  }
};

// One accumulator a chunk, on its own cache lines so the threads do not share any.
struct alignas(64) PaddedSystem {
  LinearSystem sys;
};

// Points a chunk: small enough that a few dozen chunks balance two threads on a cloud of
// 15-20k points, large enough that taking a chunk (an atomic increment) and its accumulator
// (about 350 bytes to zero and add) are negligible against its points' searches.
constexpr size_t kReductionChunk = 512;

// Chunk accumulators, sized by the first reduction and reused by every iteration.
struct ReductionWorkspace {
  explicit ReductionWorkspace(int threads) : threads(threads_or_default(threads)) {}
  int threads;
  std::vector<PaddedSystem> partial;  // one a chunk
};

// Sums add_point(i, system) over i in [0, n). add_point must only touch its own system
// and per-point state at index i.
template <class AddPoint>
LinearSystem reduce_omp(size_t n, ReductionWorkspace& ws, AddPoint&& add_point) {
  const int64_t chunks = static_cast<int64_t>((n + kReductionChunk - 1) / kReductionChunk);
  ws.partial.resize(static_cast<size_t>(chunks));
  for (auto& p : ws.partial) p.sys = LinearSystem();
#pragma omp parallel for schedule(dynamic, 1) num_threads(ws.threads) if (ws.threads > 1 && chunks > 1)
  for (int64_t c = 0; c < chunks; ++c) {
    LinearSystem& local = ws.partial[static_cast<size_t>(c)].sys;
    const size_t end = std::min(n, static_cast<size_t>(c + 1) * kReductionChunk);
    for (size_t i = static_cast<size_t>(c) * kReductionChunk; i < end; ++i) add_point(i, local);
  }
  LinearSystem total;
  for (const auto& p : ws.partial) total += p.sys;
  return total;
}

}  // namespace frame
