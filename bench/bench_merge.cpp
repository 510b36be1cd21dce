// merge_total for the balm two-robot case: from both descriptor sets in memory to T12
// (query, T0, spheres, offset, GICP, verification). The paper's TIME column.
#include "core/io/sequence.hpp"
#include "core/pipeline/offline.hpp"

#include "bench/bench_main.hpp"
#include "core/common/thread_policy.hpp"

#include <benchmark/benchmark.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

namespace {

using namespace frame;

struct Balm {
  RobotMap a, b;
  bool ok = false;
};

const Balm& balm() {
  static const Balm data = [] {
    Balm d;
    const std::string dir = std::string(FRAME_DATA_DIR) + "/balm";
    if (!std::filesystem::exists(dir + "/poses.txt")) return d;
    const auto backend = make_descriptor_backend({});
    const Sequence seq = open_sequence(dir);
    BuildOptions a, b;
    a.last = 115, a.reframe = leveled_frame(seq.poses[0]).inverse();
    b.first = 115, b.reframe = leveled_frame(seq.poses[115]).inverse();
    d.a = build_robot_map(seq, *backend, a);
    d.b = build_robot_map(seq, *backend, b);
    // B's frame moved by an arbitrary yaw and translation, as a peer's would be.
    Pose X = Pose::Identity();
    X.linear() = Rz(2.1);
    X.translation() = Eigen::Vector3d(40.0, -25.0, 1.0);
    d.b = transform_robot_map(d.b, X);
    d.ok = true;
    return d;
  }();
  return data;
}

void BM_MergeTotalBalm(benchmark::State& state) {
  const Balm& d = balm();
  if (!d.ok) {
    state.SkipWithError("../shared/data/balm not found: skipping");
    return;
  }
  const auto backend = make_descriptor_backend({});
  const MergeConfig config;
  MergeOutcome m;
  for (auto _ : state) {
    m = merge_robot_maps(d.a, d.b, *backend, config);
    benchmark::DoNotOptimize(m.T_own_peer);
  }
  state.counters["merged"] = m.status == MergeStatus::Merged;
  state.counters["query_ms"] = m.timing.query_ms;
  state.counters["registration_ms"] = m.timing.registration_ms;
  state.counters["merge_total_ms"] = m.timing.total_ms;
  state.counters["candidates_ms"] = m.timing.candidates_ms;
  state.counters["confirmations_ms"] = m.timing.confirmations_ms;
  state.counters["refinement_ms"] = m.timing.refinement_ms;
  state.counters["context_ms"] = m.timing.context_ms;
  state.counters["refinement_prepare_ms"] = m.timing.refinement_prepare_ms;
  state.counters["candidates"] = m.candidates_tried;
  state.counters["own_map_pts"] = static_cast<double>(d.a.map.size());
  state.counters["peer_sphere_pts"] = static_cast<double>(m.peer_sphere_points);
  // T12 to the last digits: a change meant to be exact must print the same line. The
  // library calls this function once per iteration-count trial: the line is printed when it
  // differs from the last one printed, so a run prints it once unless a merge is not
  // reproducible.
  const Eigen::Vector3d t = m.T_own_peer.translation();
  const Eigen::Quaterniond q(m.T_own_peer.linear());
  char line[256];
  std::snprintf(line, sizeof line, "MergeTotalBalm T12 t %.9f %.9f %.9f q %.9f %.9f %.9f %.9f rmse %.9f inliers %.9f\n",
                t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z(), m.quality.rmse_m, m.quality.common_inlier_ratio);
  static std::string printed;
  if (printed != line) std::fputs(line, stderr), printed = line;
}
BENCHMARK(BM_MergeTotalBalm)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// A competing CPU load, as a SLAM on the same computer would be: one busy-loop thread a core,
// at the merge's own priority, for as long as the object lives.
class BusyLoad {
 public:
  explicit BusyLoad(unsigned n) {
    for (unsigned i = 0; i < n; ++i)
      threads_.emplace_back([this] {
        uint64_t x = 0;
        while (!stop_.load(std::memory_order_relaxed)) benchmark::DoNotOptimize(++x);
      });
  }
  ~BusyLoad() {
    stop_ = true;
    for (auto& t : threads_) t.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
};

double merge_ms(const Balm& d, const DescriptorBackend& backend, const MergeConfig& config, MergeOutcome& m) {
  const auto t0 = std::chrono::steady_clock::now();
  m = merge_robot_maps(d.a, d.b, backend, config);
  benchmark::DoNotOptimize(m.T_own_peer);
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// merge_total quiet and with a busy-loop thread on every core, alternately in every
// iteration (the same machine state for both). Argument: the merge's OpenMP threads
// (0 = default_threads()). Run it once with OMP_WAIT_POLICY=active in the environment to
// see what spinning workers cost.
void BM_MergeUnderLoad(benchmark::State& state) {
  const Balm& d = balm();
  if (!d.ok) {
    state.SkipWithError("../shared/data/balm not found: skipping");
    return;
  }
  const auto backend = make_descriptor_backend({});
  MergeConfig config;
  config.gicp.threads = config.coarse.threads = static_cast<int>(state.range(0));
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  std::vector<double> quiet, loaded;
  MergeOutcome m;
  merge_ms(d, *backend, config, m);  // warm-up: caches, page faults, OpenMP pool
  for (auto _ : state) {
    quiet.push_back(merge_ms(d, *backend, config, m));
    BusyLoad load(cores);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the load threads are running
    loaded.push_back(merge_ms(d, *backend, config, m));
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  state.counters["threads"] = threads_or_default(config.gicp.threads);
  state.counters["passive_wait"] = passive_wait();
  state.counters["quiet_ms"] = median(quiet);
  state.counters["loaded_ms"] = median(loaded);
  state.counters["loaded_over_quiet"] = median(loaded) / median(quiet);
  state.counters["merged"] = m.status == MergeStatus::Merged;
}
BENCHMARK(BM_MergeUnderLoad)->Arg(0)->Arg(1)->Arg(2)->Iterations(7)->Unit(benchmark::kMillisecond);

}  // namespace

FRAME_BENCHMARK_MAIN()
