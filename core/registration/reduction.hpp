// The normal equations of a least-squares problem on SE(3), and their OpenMP reduction:
// every thread fills its own accumulator over a static share of the points, then the
// accumulators are summed in thread order (deterministic for a fixed thread count, and no
// atomics or critical sections in the loop).
#pragma once

#include "core/common/thread_policy.hpp"
#include "core/registration/se3.hpp"

#include <omp.h>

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

  LinearSystem& operator+=(const LinearSystem& o) {
    H += o.H;
    b += o.b;
    error += o.error;
    sq_dist += o.sq_dist;
    inliers += o.inliers;
    searches += o.searches;
    return *this;
  }
};

// One accumulator a thread, on its own cache lines so the threads do not share any.
struct alignas(64) PaddedSystem {
  LinearSystem sys;
};

// Per-thread accumulators, sized once per registration and reused by every iteration.
struct ReductionWorkspace {
  explicit ReductionWorkspace(int threads)
      : threads(threads_or_default(threads)), partial(this->threads) {}
  int threads;
  std::vector<PaddedSystem> partial;
};

// Sums add_point(i, system) over i in [0, n). add_point must only touch its own system
// and per-point state at index i.
template <class AddPoint>
LinearSystem reduce_omp(size_t n, ReductionWorkspace& ws, AddPoint&& add_point) {
  // Reset all of them: the runtime may start fewer threads than asked.
  for (auto& p : ws.partial) p.sys = LinearSystem();
#pragma omp parallel num_threads(ws.threads)
  {
    LinearSystem& local = ws.partial[omp_get_thread_num()].sys;
#pragma omp for schedule(static)
    for (int64_t i = 0; i < static_cast<int64_t>(n); ++i) add_point(static_cast<size_t>(i), local);
  }
  LinearSystem total;
  for (const auto& p : ws.partial) total += p.sys;
  return total;
}

}  // namespace frame
