// The daemon's figures, on the in-process transport (no DDS timing noise):
//   BM_EventToT12/N      event (peer discovered with N keyframes each) -> T12 published,
//                        including the sphere requests and replies; manual time = latency.
//   counters             bytes per merge (descriptor sets + sphere replies, wire bytes) vs
//                        the peer's whole map (int16 xyz, 6 bytes a voxel) and their ratio.
// CPU and memory of a daemon during a real multi-process swarm run are printed by
// tests/test_daemon_swarm.cpp (Swarm.*), which reads /proc of each framed.
#include "bench/bench_main.hpp"
#include "daemon/daemon.hpp"
#include "sim/simulate.hpp"

#include <benchmark/benchmark.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

using namespace frame;

namespace {

const sim::SimOutput& simulation(int keyframes) {
  static std::map<int, sim::SimOutput> cache;
  auto it = cache.find(keyframes);
  if (it != cache.end()) return it->second;
  sim::SimConfig c;
  c.robots = 2;
  c.keyframes = keyframes;
  c.seed = 13;
  c.sensors = {"vlp16", "os1-64"};
  c.overlap = 0.4;
  return cache.emplace(keyframes, sim::simulate(c)).first->second;
}

SensorInfo sensor_of(const sim::SimRobot& r) {
  SensorInfo s;
  s.beams = r.lidar.beams;
  s.vfov_min_deg = r.lidar.vfov_min_deg;
  s.vfov_max_deg = r.lidar.vfov_max_deg;
  s.max_range_m = r.lidar.max_range_m;
  s.estimated = false;
  return s;
}

void BM_EventToT12(benchmark::State& state) {
  spdlog::set_level(spdlog::level::warn);
  const int n = static_cast<int>(state.range(0));
  const sim::SimOutput& s = simulation(n);
  static std::atomic<int> domain{200};
  double bytes = 0, whole = 0, merged = 0, runs = 0;
  for (auto _ : state) {
    const int d = domain++;
    std::vector<std::unique_ptr<daemon::Daemon>> ds;
    std::mutex m;
    std::condition_variable cv;
    std::optional<daemon::MergeRecord> first;
    for (int r = 0; r < 2; ++r) {
      DaemonConfig c;
      c.robot_id = s.robots[r].name;
      c.transport.backend = "inproc";
      c.transport.domain_id = d;
      c.daemon.min_keyframes = n;  // the event: the peer's full descriptor set has arrived
      c.daemon.batch_period_s = 0.05;
      c.daemon.status_period_s = 0.2;
      ds.push_back(std::make_unique<daemon::Daemon>(c, transport::make_transport(c.transport)));
    }
    ds[0]->set_on_merge([&](const daemon::MergeRecord& rec) {
      std::lock_guard<std::mutex> l(m);
      if (!first) first = rec;
      cv.notify_all();
    });
    // Robot 2 first, fully ingested: robot 1's merge is then triggered by its own last
    // keyframe or the peer's last batch, whichever comes later: the event.
    ds[1]->start();
    for (int k = 0; k < n; ++k) {
      const SensorInfo si = sensor_of(s.robots[1]);
      ds[1]->add_keyframe(s.robots[1].scans[k].points, s.robots[1].poses[k], 0, &si);
    }
    ds[1]->wait_ingested(120);
    ds[0]->start();
    for (int k = 0; k < n; ++k) {
      const SensorInfo si = sensor_of(s.robots[0]);
      ds[0]->add_keyframe(s.robots[0].scans[k].points, s.robots[0].poses[k], 0, &si);
    }
    std::unique_lock<std::mutex> l(m);
    cv.wait_for(l, std::chrono::seconds(120), [&] { return first.has_value(); });
    if (!first) {
      state.SkipWithError("no merge within 120 s");
      break;
    }
    state.SetIterationTime(first->latency_ms / 1000.0);
    bytes += static_cast<double>(first->descriptor_bytes + first->submap_bytes);
    whole += static_cast<double>(first->peer_map_points) * 6.0;
    merged += first->result.status == "merged" ? 1 : 0;
    ++runs;
    l.unlock();
    for (auto& dm : ds) dm->stop();
  }
  if (runs > 0) {
    state.counters["bytes_per_merge"] = bytes / runs;
    state.counters["whole_map_bytes"] = whole / runs;
    state.counters["bytes_ratio"] = whole > 0 ? bytes / whole : 0;
    state.counters["merged_fraction"] = merged / runs;
  }
}
BENCHMARK(BM_EventToT12)->Arg(60)->Arg(120)->Arg(240)->Iterations(3)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace

FRAME_BENCHMARK_MAIN()
