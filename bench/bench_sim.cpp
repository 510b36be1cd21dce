// Simulator speed: a whole run (3 robots x 300 keyframes, vlp16, the brief's target of
// "seconds on 2 cores"), single scans per sensor, world generation, and the dense
// 1-5 M point maps used by the scale benchmarks.
#include "bench/bench_main.hpp"
#include "sim/simulate.hpp"

#include <benchmark/benchmark.h>

namespace {

using namespace frame::sim;

SimConfig run_config(int robots, int keyframes, const std::string& sensor) {
  SimConfig c;
  c.world.length_m = 1500;
  c.robots = robots;
  c.keyframes = keyframes;
  c.sensors = {sensor};
  c.seed = 7;
  return c;
}

// The brief's target: 3 x 300 keyframes of a 16-beam sensor, in memory (OpenMP over scans).
void BM_Simulate3x300Vlp16(benchmark::State& state) {
  const SimConfig c = run_config(3, 300, "vlp16");
  size_t points = 0, scans = 0;
  for (auto _ : state) {
    SimOutput s = simulate(c);
    points = scans = 0;
    for (const auto& r : s.robots)
      for (const auto& sc : r.scans) points += sc.points.size(), ++scans;
    benchmark::DoNotOptimize(s);
  }
  state.counters["scans"] = static_cast<double>(scans);
  state.counters["points_per_scan"] = static_cast<double>(points) / scans;
}
BENCHMARK(BM_Simulate3x300Vlp16)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

// One scan (rays spread over OpenMP threads), per sensor model.
void BM_RenderScan(benchmark::State& state, const std::string& sensor) {
  const SimOutput s = plan_simulation(run_config(1, 50, sensor));
  size_t k = 0, points = 0, n = 0;
  for (auto _ : state) {
    const SimScan scan = render_robot_scan(s, 0, k++ % 50, true);
    points += scan.points.size(), ++n;
    benchmark::DoNotOptimize(scan);
  }
  state.counters["points_per_scan"] = static_cast<double>(points) / n;
  state.counters["rays"] = s.robots[0].lidar.beams * s.robots[0].lidar.columns();
}
BENCHMARK_CAPTURE(BM_RenderScan, vlp16, std::string("vlp16"))->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderScan, os1_64, std::string("os1-64"))->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RenderScan, os0_128, std::string("os0-128"))->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_MakeWorld(benchmark::State& state) {
  WorldConfig wc;
  wc.length_m = static_cast<double>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(make_world(wc));
}
BENCHMARK(BM_MakeWorld)->Arg(500)->Arg(2000)->Arg(5000)->Unit(benchmark::kMillisecond);

// A robot's dense map (walls within 40 m of its 300 m path), 1 and 5 million points.
void BM_SampleRobotMap(benchmark::State& state) {
  const SimOutput s = plan_simulation(run_config(1, 300, "vlp16"));
  const size_t n = static_cast<size_t>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(sample_robot_map(s, 0, n, 40.0, 3));
  state.counters["points"] = static_cast<double>(n);
}
BENCHMARK(BM_SampleRobotMap)->Arg(1000000)->Arg(5000000)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();

void BM_SampleWorldSurface(benchmark::State& state) {
  WorldConfig wc;
  wc.length_m = 3000;
  const SimWorld w = make_world(wc);
  const size_t n = static_cast<size_t>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(sample_world_surface(w, n, 3));
}
BENCHMARK(BM_SampleWorldSurface)->Arg(1000000)->Arg(5000000)->Unit(benchmark::kMillisecond)->Iterations(1)->UseRealTime();

}  // namespace

FRAME_BENCHMARK_MAIN()
