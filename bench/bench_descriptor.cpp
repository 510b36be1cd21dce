// Descriptor extraction per scan: a real ~120k-point KITTI scan (kitti00/scans/000094.bin,
// skipped with a message when the data is absent) and a synthetic scan of the same size
// (always runs). Also the yaw estimate between two descriptors.
#include "bench/bench_main.hpp"
#include "core/descriptor/descriptor.hpp"
#include "core/io/sequence.hpp"

#include <benchmark/benchmark.h>

#include <filesystem>
#include <random>

namespace {

using namespace frame;

std::string kitti_scan() {
  const char* env = std::getenv("FRAME_DATA_DIR");
  return std::string(env ? env : FRAME_DATA_DIR) + "/kitti00/scans/000094.bin";
}

// 64 rings x 1900 columns hitting a 30 x 16 m room of 4 m height and the floor below:
// ~120k points, the size of a KITTI scan.
Cloud synthetic_scan() {
  Cloud c;
  std::mt19937 rng(1);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  for (int b = 0; b < 64; ++b) {
    const double e = (-25.0 + b * 27.0 / 63) * M_PI / 180;
    for (int k = 0; k < 1900; ++k) {
      const double a = 2 * M_PI * k / 1900;
      const Eigen::Vector3d d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
      double t = 1e9;
      if (std::abs(d.x()) > 1e-9) t = std::min(t, (d.x() > 0 ? 20.0 : 10.0) / std::abs(d.x()));
      if (std::abs(d.y()) > 1e-9) t = std::min(t, (d.y() > 0 ? 6.0 : 10.0) / std::abs(d.y()));
      if (d.z() < 0) t = std::min(t, 1.7 / -d.z());
      if (d.z() > 0) t = std::min(t, 2.3 / d.z());
      c.push_back((d * (t + noise(rng))).cast<float>());
    }
  }
  return c;
}

Pose tilted() {
  Pose T = Pose::Identity();
  T.linear() = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX())).toRotationMatrix();
  return T;
}

void run_compute(benchmark::State& state, const Cloud& scan) {
  const auto backend = make_descriptor_backend(DescriptorConfig{});
  const Pose T = tilted();
  for (auto _ : state) benchmark::DoNotOptimize(backend->compute(scan, T, {}));
  state.counters["points"] = static_cast<double>(scan.size());
}

void BM_DescriptorKitti(benchmark::State& state) {
  if (!std::filesystem::exists(kitti_scan())) {
    state.SkipWithError(("real data not found at " + kitti_scan() + "; skipping (see ../shared/data/README.md)").c_str());
    return;
  }
  run_compute(state, load_cloud(kitti_scan()));
}
BENCHMARK(BM_DescriptorKitti)->Unit(benchmark::kMillisecond);

void BM_DescriptorSynthetic(benchmark::State& state) { run_compute(state, synthetic_scan()); }
BENCHMARK(BM_DescriptorSynthetic)->Unit(benchmark::kMillisecond);

void BM_EstimateYaw(benchmark::State& state) {
  const auto backend = make_descriptor_backend(DescriptorConfig{});
  const Cloud scan = synthetic_scan();
  const Descriptor a = backend->compute(scan, Pose::Identity(), {}), b = backend->compute(scan, tilted(), {});
  for (auto _ : state) benchmark::DoNotOptimize(backend->estimate_yaw(a, b));
}
BENCHMARK(BM_EstimateYaw)->Unit(benchmark::kMicrosecond);

}  // namespace

FRAME_BENCHMARK_MAIN()
