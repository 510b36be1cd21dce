// Next to a ROS 2 SLAM, a 128-beam LiDAR at 10 Hz must be ingested without falling behind:
// every cloud within the 100 ms between two clouds. The clouds are an Ouster-like organised
// PointCloud2 (128 rows x 2048 columns = 262144 points, point_step 48: x y z, intensity, t,
// reflectivity, ring, ambient, range, padding; no return = NaN), rendered by the simulator's
// os0-128 model at 2048 columns in a mine, registered in the map frame (as FAST-LIO and
// LIO-SAM publish them).
//   BM_Decode            decode_xyz alone
//   BM_BridgePerCloud    what the bridge's worker does for a cloud: pair with its pose,
//                        keyframe check, decode, back to the sensor frame
//   BM_KeyframeIngest    the worst case, every cloud a keyframe: the bridge's work plus the
//                        daemon's ingest (descriptor, voxel map) until the keyframe is in
// Counters: budget_ratio = wall time per cloud / 100 ms (below 1 keeps up with 10 Hz);
// cpu_budget_ratio = process CPU time per cloud (every thread: the daemon's ingest thread
// and its OpenMP workers too) / 100 ms, which is what a shared, loaded machine does not
// distort. Keyframes are ~1 m apart, so at 10 Hz most clouds cost only the pairing:
// BM_KeyframeIngest is the bound for a robot that moves 1 m every 100 ms.
#include "daemon/daemon.hpp"
#include "sim/simulate.hpp"
#include "transport/ros2/keyframes.hpp"
#include "transport/ros2/pointcloud2.hpp"

#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

using namespace frame;
namespace r2 = frame::transport::ros2;

namespace {

constexpr int kRows = 128, kCols = 2048;
constexpr uint32_t kStep = 48;
constexpr double kBudgetS = 0.1;  // 10 Hz
constexpr int kScans = 6;

struct Run {
  std::vector<r2::PointCloud2> clouds;  // map frame
  std::vector<Pose> poses;
};

// Sensor-frame points into an organised grid by their beam (elevation) and column
// (azimuth), then into the map frame; cells without a return are NaN.
r2::PointCloud2 organised(const Cloud& scan, const Pose& T, const sim::LidarModel& m, double stamp) {
  r2::PointCloud2 c;
  c.header.stamp = r2::from_seconds(stamp);
  c.header.frame_id = "odom";
  c.height = kRows;
  c.width = kCols;
  c.fields = {{"x", 0, 7, 1}, {"y", 4, 7, 1}, {"z", 8, 7, 1}, {"intensity", 16, 7, 1}, {"t", 20, 6, 1},
              {"reflectivity", 24, 4, 1}, {"ring", 26, 4, 1}, {"ambient", 28, 4, 1}, {"range", 32, 6, 1}};
  c.point_step = kStep;
  c.row_step = kStep * kCols;
  c.data.assign(static_cast<size_t>(c.row_step) * kRows, 0);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (size_t i = 0; i < c.data.size(); i += kStep)
    for (int a = 0; a < 3; ++a) std::memcpy(c.data.data() + i + 4 * a, &nan, 4);
  const Eigen::Isometry3f Tf = T.cast<float>();
  for (const auto& p : scan) {
    const double el = std::atan2(p.z(), std::hypot(p.x(), p.y())) * 180.0 / M_PI;
    const double az = std::atan2(p.y(), p.x());
    const int row = std::clamp(static_cast<int>(std::lround((el - m.vfov_min_deg) / (m.vfov_max_deg - m.vfov_min_deg) * (kRows - 1))), 0, kRows - 1);
    const int col = std::clamp(static_cast<int>((az + M_PI) / (2 * M_PI) * kCols), 0, kCols - 1);
    const Eigen::Vector3f q = Tf * p;
    std::memcpy(c.data.data() + static_cast<size_t>(row) * c.row_step + static_cast<size_t>(col) * kStep, q.data(), 12);
  }
  return c;
}

const Run& run() {
  static const Run r = [] {
    sim::SimConfig c;
    c.robots = 1;
    c.keyframes = kScans;
    c.seed = 5;
    c.sensors = {"os0-128"};
    c.hres_deg = 360.0 / kCols;
    const sim::SimOutput s = sim::simulate(c);
    Run out;
    const auto& rb = s.robots[0];
    for (int k = 0; k < kScans; ++k) {
      out.clouds.push_back(organised(rb.scans[k].points, rb.poses[k], rb.lidar, 100.0 + 0.1 * k));
      out.poses.push_back(rb.poses[k]);
    }
    return out;
  }();
  return r;
}

double process_cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// Process CPU over the timed parts only.
struct CpuMeter {
  double total = 0, t0 = 0;
  void start() { t0 = process_cpu_s(); }
  void stop() { total += process_cpu_s() - t0; }
};

void finish(benchmark::State& state, double seconds, const CpuMeter& cpu, size_t points) {
  const double n = static_cast<double>(state.iterations());
  state.counters["ms_per_cloud"] = seconds / n * 1e3;
  state.counters["budget_ratio"] = seconds / n / kBudgetS;
  state.counters["cpu_ms_per_cloud"] = cpu.total / n * 1e3;
  state.counters["cpu_budget_ratio"] = cpu.total / n / kBudgetS;
  state.counters["points"] = static_cast<double>(points);
}

void BM_Decode(benchmark::State& state) {
  const Run& r = run();
  double total = 0;
  CpuMeter cpu;
  size_t k = 0, points = 0;
  for (auto _ : state) {
    cpu.start();
    const auto t0 = std::chrono::steady_clock::now();
    r2::DecodedCloud d = r2::decode_xyz(r.clouds[k % kScans]);
    benchmark::DoNotOptimize(d.points.data());
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    cpu.stop();
    state.SetIterationTime(dt);
    total += dt;
    points = d.points.size();
    ++k;
  }
  finish(state, total, cpu, points);
}
BENCHMARK(BM_Decode)->UseManualTime()->Unit(benchmark::kMillisecond);

void BM_BridgePerCloud(benchmark::State& state) {
  const Run& r = run();
  r2::PosePairer<r2::PointCloud2> pairer(r2::PairingConfig{0.01});
  r2::KeyframeSelector selector(r2::KeyframeThresholds{0.0, 0.0});  // every cloud a keyframe
  double total = 0, stamp = 0;
  CpuMeter cpu;
  size_t k = 0, points = 0;
  for (auto _ : state) {
    r2::PointCloud2 msg = r.clouds[k % kScans];  // the bridge gets it moved from DDS: not timed
    stamp += 0.1;
    msg.header.stamp = r2::from_seconds(stamp);
    const Pose& T = r.poses[k % kScans];
    cpu.start();
    const auto t0 = std::chrono::steady_clock::now();
    pairer.add_pose(stamp + 0.002, T);
    for (auto& pair : pairer.add_cloud(stamp, std::move(msg))) {
      if (!selector.due(pair.pose)) continue;
      r2::DecodedCloud d = r2::decode_xyz(pair.cloud);
      r2::to_sensor_frame(d.points, pair.pose);
      selector.taken(pair.pose);
      points = d.points.size();
      benchmark::DoNotOptimize(d.points.data());
    }
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    cpu.stop();
    state.SetIterationTime(dt);
    total += dt;
    ++k;
  }
  finish(state, total, cpu, points);
}
BENCHMARK(BM_BridgePerCloud)->UseManualTime()->Unit(benchmark::kMillisecond);

void BM_KeyframeIngest(benchmark::State& state) {
  spdlog::set_level(spdlog::level::warn);
  const Run& r = run();
  DaemonConfig c;
  c.robot_id = "bench";
  c.transport.backend = "inproc";
  c.transport.domain_id = 900;
  daemon::Daemon d(c, transport::make_transport(c.transport));
  d.start();
  double total = 0;
  CpuMeter cpu;
  size_t k = 0, points = 0;
  for (auto _ : state) {
    cpu.start();
    const auto t0 = std::chrono::steady_clock::now();
    r2::DecodedCloud dc = r2::decode_xyz(r.clouds[k % kScans]);
    const Pose& T = r.poses[k % kScans];
    r2::to_sensor_frame(dc.points, T);
    points = dc.points.size();
    d.add_keyframe(std::move(dc.points), T, 0.1 * static_cast<double>(k));
    d.wait_ingested(10.0);
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    cpu.stop();
    state.SetIterationTime(dt);
    total += dt;
    ++k;
  }
  d.stop();
  finish(state, total, cpu, points);
}
BENCHMARK(BM_KeyframeIngest)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(30);

}  // namespace

BENCHMARK_MAIN();
