#include "core/pipeline/offline.hpp"

#include "core/common/thread_policy.hpp"
#include "core/scan/sensor.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <omp.h>

namespace frame {

namespace {
using Clock = std::chrono::steady_clock;
double ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }
}  // namespace

RobotMap build_robot_map(const Sequence& seq, const DescriptorBackend& backend, const BuildOptions& opt,
                         BuildStats* stats) {
  const std::optional<SensorInfo> sensor = seq.has_sensor_yaml ? std::optional(seq.sensor) : std::nullopt;
  return build_robot_map([&](size_t k) { return load_scan(seq, k); }, seq.poses, sensor, backend, opt, stats);
}

RobotMap build_robot_map(const ScanSource& scan_of, const std::vector<Pose>& poses,
                         const std::optional<SensorInfo>& sensor_in, const DescriptorBackend& backend,
                         const BuildOptions& opt, BuildStats* stats) {
  RobotMap robot;
  robot.map = VoxelMap(opt.map_voxel_m);
  BuildStats st;
  const size_t first = std::min(opt.first, poses.size());
  const size_t last = std::min(opt.last, poses.size());
  SensorInfo sensor = sensor_in.value_or(SensorInfo{});
  bool sensor_known = sensor_in.has_value();

  // Scans are loaded and described in parallel a block at a time, then inserted in order:
  // the map and the keyframe list come out the same whatever the thread count.
  const size_t block = 16;
  for (size_t b = first; b < last; b += block) {
    const size_t n = std::min(block, last - b);
    std::vector<Cloud> scans(n);
    std::vector<Descriptor> desc(n);
    std::vector<std::string> errors(n);
    const auto t0 = Clock::now();
#pragma omp parallel for schedule(dynamic) num_threads(threads_or_default(opt.threads))
    for (size_t i = 0; i < n; ++i) {
      try {
        scans[i] = scan_of(b + i);
        if (opt.scan_filter) scans[i] = opt.scan_filter(scans[i]);
      } catch (const std::exception& e) {  // InputError: truncated/corrupt; never escapes OpenMP
        errors[i] = e.what();
      }
    }
    const auto t1 = Clock::now();
    if (!sensor_known) {
      for (size_t i = 0; i < n && !sensor_known; ++i)
        if (errors[i].empty() && scans[i].size() > 1000) { sensor = estimate_sensor(scans[i]); sensor_known = true; }
    }
#pragma omp parallel for schedule(dynamic) num_threads(threads_or_default(opt.threads))
    for (size_t i = 0; i < n; ++i)
      if (errors[i].empty()) desc[i] = backend.compute(scans[i], poses[b + i], sensor);
    const auto t2 = Clock::now();
    for (size_t i = 0; i < n; ++i) {
      if (!errors[i].empty()) {
        spdlog::warn("skipping scan {}: {}", b + i, errors[i]);
        ++st.skipped_scans;
        continue;
      }
      const Pose T = opt.reframe * poses[b + i];
      robot.map.insert(scans[i], T);
      robot.keyframes.push_back({static_cast<int>(b + i), T, std::move(desc[i])});
    }
    st.load_ms += ms(t1 - t0) + ms(Clock::now() - t2);
    st.descriptors_ms += ms(t2 - t1);
  }
  st.keyframes = robot.keyframes.size();
  if (stats) *stats = st;
  return robot;
}

RobotMap transform_robot_map(const RobotMap& robot, const Pose& T) {
  RobotMap out;
  out.keyframes = robot.keyframes;
  for (auto& kf : out.keyframes) kf.T_map_sensor = T * kf.T_map_sensor;
  out.map = VoxelMap(robot.map.voxel_size());
  const Cloud pts = robot.map.points();
  Cloud moved;
  moved.reserve(pts.size());
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  for (const auto& p : pts) moved.emplace_back(R * p + t);
  out.map.insert(moved);
  return out;
}

MergeOutcome merge_robot_maps(const RobotMap& own, const RobotMap& peer, const DescriptorBackend& backend,
                              const MergeConfig& config) {
  // The peer answers a sphere request from its own map, around its own keyframe.
  std::vector<int> position(peer.keyframes.empty() ? 0 : peer.keyframes.back().keyframe + 1, -1);
  for (size_t i = 0; i < peer.keyframes.size(); ++i) position[peer.keyframes[i].keyframe] = static_cast<int>(i);
  const SphereRequest request = [&](int keyframe, double r) -> std::optional<Cloud> {
    if (keyframe < 0 || keyframe >= static_cast<int>(position.size()) || position[keyframe] < 0) return std::nullopt;
    return peer.map.sphere(peer.keyframes[position[keyframe]].T_map_sensor.translation(), r);
  };
  return merge_maps(own, peer.keyframes, request, backend, config);
}

}  // namespace frame
