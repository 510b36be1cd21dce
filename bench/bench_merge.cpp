// merge_total for the balm two-robot case: from both descriptor sets in memory to T12
// (query, T0, spheres, offset, GICP, verification). The paper's TIME column.
#include "core/io/sequence.hpp"
#include "core/pipeline/offline.hpp"

#include <benchmark/benchmark.h>

#include <filesystem>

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
  state.counters["candidates"] = m.candidates_tried;
  state.counters["own_map_pts"] = static_cast<double>(d.a.map.size());
  state.counters["peer_sphere_pts"] = static_cast<double>(m.peer_sphere_points);
}
BENCHMARK(BM_MergeTotalBalm)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
