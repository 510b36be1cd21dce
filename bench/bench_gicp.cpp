// This GICP against pcl::GeneralizedIterativeClosestPoint on the KITTI 00 pairs
// (../shared/data/kitti00): same downsampled inputs, same start (identity), same
// neighbourhoods, outlier distance and convergence thresholds, same binary. Each timed run
// includes everything after downsampling (covariances, k-d trees, iterations) for both.
// Counters: ms of each, the time ratio pcl/frame (wall clock, and CPU time of all threads),
// and both errors against the ground truth.
// Also times estimate_offset on a balm sphere pair whose keyframes are ~4 m apart.
#include "bench/data_dir.hpp"
#include "bench/bench_main.hpp"
#include "bench/pcl_gicp_baseline.hpp"
#include "core/io/frame_indexed.hpp"
#include "core/io/sequence.hpp"
#include "core/registration/coarse.hpp"
#include "core/registration/gicp.hpp"
#include "core/submap/voxel.hpp"

#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

namespace {

using frame::Cloud;
using frame::Pose;

constexpr double kVoxel = 0.25;

struct Pair {
  std::string name;
  Cloud target, source;
  Pose truth;
};

// The five pairs of kitti00/pairs.txt, loaded and downsampled once.
const std::vector<Pair>& kitti_pairs() {
  static const std::vector<Pair> pairs = [] {
    std::vector<Pair> out;
    const std::string dir = frame::bench::data_dir() + "/kitti00/";
    auto scan = [&](int frame) { return frame::voxel_downsample(frame::load_cloud(frame::indexed_scan_path(dir + "scans", frame)), kVoxel); };
    for (const frame::ScanPair& p : frame::read_scan_pairs(dir + "pairs.txt"))
      out.push_back({std::to_string(p.target) + "-" + std::to_string(p.source), scan(p.target), scan(p.source), p.T_target_source});
    return out;
  }();
  return pairs;
}

frame::GicpConfig gicp_config() {
  frame::GicpConfig c;  // k = 20, 1.0 m, eps 1e-5 rad / 1e-4 m
  c.max_iterations = 64;
  return c;
}

Pose run_frame(const Pair& p, const frame::GicpConfig& c) {
  return frame::align_gicp(p.target, p.source, Pose::Identity(), c).T_target_source;
}

// The same with the covariances from voxel moments (not the merge's: covariance.hpp says why).
Pose run_frame_moments(const Pair& p, const frame::GicpConfig& c) {
  const auto t = frame::prepare_gicp_cloud_from_moments(p.target, kVoxel, c);
  const auto s = frame::prepare_gicp_cloud_from_moments(p.source, kVoxel, c);
  return frame::align_gicp(*t, *s, Pose::Identity(), c).T_target_source;
}

bool have_kitti(benchmark::State& state) {
  if (std::filesystem::exists(frame::bench::data_dir() + "/kitti00/pairs.txt") && !kitti_pairs().empty()) return true;
  state.SkipWithError(("real data not found at " + frame::bench::data_dir() +
                       "/kitti00 (../shared/data is absent; see its README); skipping").c_str());
  return false;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// The process's CPU time (every thread's), in ms: on a machine shared with other jobs the
// wall-clock ratio follows their load, the CPU ratio much less.
double process_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

// Both GICPs on one pair in every iteration, timed separately: the ratio is measured under
// the same machine load. The iteration time reported by the framework is the sum.
void BM_GicpVsPcl(benchmark::State& state) {
  if (!have_kitti(state)) return;
  const Pair& p = kitti_pairs().at(static_cast<size_t>(state.range(0)));
  state.SetLabel(p.name + (state.range(1) == 1 ? " moments" : " knn"));
  const frame::GicpConfig c = gicp_config();
  const auto target = frame::baseline::to_pcl(p.target), source = frame::baseline::to_pcl(p.source);
  double frame_ms = 0, pcl_ms = 0, frame_cpu_ms = 0, pcl_cpu_ms = 0;
  Pose T_frame, T_pcl;
  const bool moments = state.range(1) == 1;
  for (auto _ : state) {
    auto t0 = std::chrono::steady_clock::now();
    double c0 = process_cpu_ms();
    T_frame = moments ? run_frame_moments(p, c) : run_frame(p, c);
    frame_ms += ms_since(t0);
    frame_cpu_ms += process_cpu_ms() - c0;
    t0 = std::chrono::steady_clock::now();
    c0 = process_cpu_ms();
    T_pcl = frame::baseline::pcl_gicp(target, source, c);
    pcl_ms += ms_since(t0);
    pcl_cpu_ms += process_cpu_ms() - c0;
    benchmark::DoNotOptimize(T_frame);
    benchmark::DoNotOptimize(T_pcl);
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["points"] = static_cast<double>(p.source.size());
  state.counters["frame_ms"] = frame_ms / n;
  state.counters["pcl_ms"] = pcl_ms / n;
  state.counters["speedup"] = pcl_ms / frame_ms;
  // The same in CPU time: this GICP's threads all count, so it is its work against PCL's.
  state.counters["cpu_speedup"] = pcl_cpu_ms / frame_cpu_ms;
  state.counters["frame_t_cm"] = 100.0 * frame::translation_error(p.truth, T_frame);
  state.counters["pcl_t_cm"] = 100.0 * frame::translation_error(p.truth, T_pcl);
  state.counters["frame_r_deg"] = frame::rotation_error_deg(p.truth, T_frame);
  state.counters["pcl_r_deg"] = frame::rotation_error_deg(p.truth, T_pcl);
  // The fitted transform to 9 digits, for comparing two builds' results pair by pair (the
  // error counters above round away what a change of summation order moves).
  const Eigen::Quaterniond q(T_frame.linear());
  const Eigen::Vector3d& t = T_frame.translation();
  std::fprintf(stderr, "GicpVsPcl %s %s T t %.9f %.9f %.9f q %.9f %.9f %.9f %.9f\n", p.name.c_str(),
               moments ? "moments" : "knn", t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z());
}
// Arg 1: this GICP's covariances from the k nearest neighbours (0, as PCL's) or from voxel
// moments (1).
BENCHMARK(BM_GicpVsPcl)->ArgsProduct({{0, 1, 2, 3, 4}, {0, 1}})->Iterations(3)->Unit(benchmark::kMillisecond);

// This GICP alone (prepare both clouds + align), for the framework's own statistics, and
// the fit's work: linearisations, correspondence searches (of those, from a neighbour list)
// and inliers. With few iterations (5 on 94-95) the fixed cost (the covariances' k nearest
// neighbours, the trees) is most of a fit.
void BM_FrameGicp(benchmark::State& state) {
  if (!have_kitti(state)) return;
  const Pair& p = kitti_pairs().at(static_cast<size_t>(state.range(0)));
  state.SetLabel(p.name);
  const frame::GicpConfig c = gicp_config();
  frame::GicpResult r;
  for (auto _ : state) {
    r = frame::align_gicp(p.target, p.source, Pose::Identity(), c);
    benchmark::DoNotOptimize(r);
  }
  state.counters["iterations"] = r.iterations;
  state.counters["searches"] = static_cast<double>(r.searches);
  state.counters["list_searches"] = static_cast<double>(r.list_searches);
  state.counters["inliers"] = static_cast<double>(r.inliers);
  state.counters["source"] = static_cast<double>(p.source.size());
}
BENCHMARK(BM_FrameGicp)->DenseRange(0, 4)->Unit(benchmark::kMillisecond);

// The parts: preparing one cloud (k-d tree, neighbour grid and every covariance, which a
// fit would compute on first use), and aligning prepared clouds (their covariances computed
// by the first iteration's fit).
void BM_FramePrepare(benchmark::State& state) {
  if (!have_kitti(state)) return;
  const Pair& p = kitti_pairs().at(0);
  const frame::GicpConfig c = gicp_config();
  for (auto _ : state) {
    const frame::GicpCloudPtr prepared = frame::prepare_gicp_cloud(p.target, c);
    benchmark::DoNotOptimize(frame::gicp_cloud_covariances(*prepared).data());
  }
  state.counters["points"] = static_cast<double>(p.target.size());
}
BENCHMARK(BM_FramePrepare)->Unit(benchmark::kMillisecond);

void BM_FrameAlignPrepared(benchmark::State& state) {
  if (!have_kitti(state)) return;
  const Pair& p = kitti_pairs().at(0);
  const frame::GicpConfig c = gicp_config();
  const auto t = frame::prepare_gicp_cloud(p.target, c), s = frame::prepare_gicp_cloud(p.source, c);
  for (auto _ : state) benchmark::DoNotOptimize(frame::align_gicp(*t, *s, Pose::Identity(), c));
}
BENCHMARK(BM_FrameAlignPrepared)->Unit(benchmark::kMillisecond);

// estimate_offset on a real sphere pair: balm A scan 7 / B scan 121 (3.9 m apart), r = 10 m,
// 0.25 m voxels, B's sphere moved by a known transform, T0 from the keyframe positions with a
// 2 deg yaw error (as tests/test_registration_offset.cpp does).
struct OffsetCase {
  Cloud target, source;
  Pose T0, truth;
  frame::SphereRegion sphere;
};

const OffsetCase* offset_case() {
  static const std::unique_ptr<OffsetCase> c = []() -> std::unique_ptr<OffsetCase> {
    const std::string dir = frame::bench::data_dir() + "/balm";
    if (!std::filesystem::exists(dir + "/poses.txt")) return nullptr;
    const frame::Sequence seq = frame::open_sequence(dir);
    frame::VoxelMap a(0.1), b(0.1);
    for (size_t k = 0; k < seq.size(); ++k) (k <= 114 ? a : b).insert(frame::load_scan(seq, k), seq.poses[k]);
    auto out = std::make_unique<OffsetCase>();
    const Eigen::Vector3d pa = seq.poses[7].translation(), pb = seq.poses[121].translation();
    Pose G = Pose::Identity();
    G.linear() = frame::Rz(-71.0 * M_PI / 180.0);
    G.translation() = Eigen::Vector3d(23.0, 9.0, -1.2);
    out->truth = G.inverse();
    out->target = frame::voxel_downsample(a.sphere(pa, 10.0), 0.25);
    for (const auto& p : frame::voxel_downsample(b.sphere(pb, 10.0), 0.25))
      out->source.push_back((G * p.cast<double>()).cast<float>());
    out->T0 = Pose::Identity();
    out->T0.linear() = frame::Rz(2.0 * M_PI / 180.0) * out->truth.linear();
    out->T0.translation() = pa - out->T0.linear() * (G * pb);
    out->sphere.center = pa;
    out->sphere.r = 10.0;
    return out;
  }();
  return c.get();
}

void BM_EstimateOffset(benchmark::State& state) {
  const OffsetCase* c = offset_case();
  if (!c) {
    state.SkipWithError(("real data not found at " + frame::bench::data_dir() + "/balm (../shared/data is absent; see its README); skipping").c_str());
    return;
  }
  const frame::CoarseConfig config;
  frame::CoarseResult r;
  for (auto _ : state) {
    r = frame::estimate_offset(c->target, c->source, c->T0, config, c->sphere);
    benchmark::DoNotOptimize(r);
  }
  state.counters["target_pts"] = static_cast<double>(c->target.size());
  state.counters["source_pts"] = static_cast<double>(c->source.size());
  state.counters["T0_off_m"] = frame::translation_error(c->truth, c->T0);
  state.counters["t_err_m"] = frame::translation_error(c->truth, r.T_target_source);
  state.counters["r_err_deg"] = frame::rotation_error_deg(c->truth, r.T_target_source);
  state.counters["score"] = r.score;
  state.counters["hypotheses"] = r.hypotheses;
}
BENCHMARK(BM_EstimateOffset)->Unit(benchmark::kMillisecond);

}  // namespace

FRAME_BENCHMARK_MAIN()
