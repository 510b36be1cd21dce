#include "core/pipeline/offline.hpp"

#include "core/common/thread_policy.hpp"
#include "core/scan/sensor.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <omp.h>

namespace frame {

namespace {
using Clock = std::chrono::steady_clock;
double ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

// The voxels a map of `total` scans will hold, from the `voxels` of its first `done` scans:
// a robot reaches new ground at a roughly steady rate and revisits some of it, so this
// overestimates (balm: 1.15x for scans 0-114, 1.75x for 115-176), which a voxel table on huge
// pages absorbs. At most kMaxReserveGrowth times the voxels seen: beyond that (ranges far
// longer than the first block, scans of very different sizes) the table grows by doubling.
// Only the index's size depends on it, never the map's contents.
constexpr size_t kMaxReserveGrowth = 8;
size_t expected_voxels(size_t voxels, size_t done, size_t total) {
  if (done == 0) return 0;
  return std::min(voxels * kMaxReserveGrowth, static_cast<size_t>(static_cast<double>(voxels) * total / done));
}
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
  // the map and the keyframe list come out the same whatever the thread count. Inserting
  // into the voxel map is serial (one index); it runs on one thread while the others read,
  // describe and move the next block, so loading costs about max(those, insert), not
  // their sum. Until the sensor is known (estimated from the first usable scan when the
  // sequence gives none) a block is read first and described after.
  struct Block {
    size_t first = 0;
    std::vector<Cloud> scans;
    std::vector<VoxelMap::Prepared> moved;  // scans in the map frame, with their voxel keys
    std::vector<Descriptor> desc;
    std::vector<std::string> errors;
  };
  // The voxel index is sized once, after the first block with a usable scan: an index grown
  // by doubling from empty rehashes and faults in its whole size again at every step.
  bool reserved = false;
  auto insert_block = [&](Block& blk) {
    const auto t = Clock::now();
    for (size_t i = 0; i < blk.scans.size(); ++i) {
      if (!blk.errors[i].empty()) {
        spdlog::warn("skipping scan {}: {}", blk.first + i, blk.errors[i]);
        ++st.skipped_scans;
        continue;
      }
      robot.map.insert(blk.moved[i]);
      robot.keyframes.push_back({static_cast<int>(blk.first + i), opt.reframe * poses[blk.first + i], std::move(blk.desc[i])});
    }
    if (!reserved && !robot.keyframes.empty()) {
      const size_t done = blk.first + blk.scans.size() - first;
      robot.map.reserve(expected_voxels(robot.map.size(), done, last - first));
      reserved = true;
    }
    blk.scans.clear();
    blk.moved.clear();
    st.insert_ms += ms(Clock::now() - t);
  };
  auto read = [&](Block& blk, size_t i) {
    try {
      blk.scans[i] = scan_of(blk.first + i);
      if (opt.scan_filter) blk.scans[i] = opt.scan_filter(blk.scans[i]);
    } catch (const std::exception& e) {  // InputError: truncated/corrupt; never escapes OpenMP
      blk.errors[i] = e.what();
    }
  };
  std::vector<double> describe_ms(static_cast<size_t>(std::max(1, threads_or_default(opt.threads))), 0.0);
  auto describe = [&](Block& blk, size_t i) {
    if (!blk.errors[i].empty()) return;
    const auto t = Clock::now();
    blk.desc[i] = backend.compute(blk.scans[i], poses[blk.first + i], sensor);
    blk.moved[i] = robot.map.prepare(blk.scans[i], opt.reframe * poses[blk.first + i]);
    blk.scans[i] = Cloud();  // the block keeps the moved copy only
    describe_ms[static_cast<size_t>(omp_get_thread_num()) % describe_ms.size()] += ms(Clock::now() - t);
  };
  const int nt = threads_or_default(opt.threads);
  const size_t block = 16;
  Block done;  // read and described, not inserted yet
  for (size_t b = first; b < last; b += block) {
    const size_t n = std::min(block, last - b);
    Block cur;
    cur.first = b;
    cur.scans.resize(n);
    cur.moved.resize(n);
    cur.desc.resize(n);
    cur.errors.resize(n);
    const auto t0 = Clock::now();
    const bool fused = sensor_known;
#pragma omp parallel num_threads(nt)
    {
#pragma omp single nowait
      insert_block(done);
#pragma omp for schedule(dynamic)
      for (size_t i = 0; i < n; ++i) {
        read(cur, i);
        if (fused) describe(cur, i);
      }
    }
    if (!fused) {
      for (size_t i = 0; i < n && !sensor_known; ++i)
        if (cur.errors[i].empty() && cur.scans[i].size() > 1000) { sensor = estimate_sensor(cur.scans[i]); sensor_known = true; }
#pragma omp parallel for schedule(dynamic) num_threads(nt)
      for (size_t i = 0; i < n; ++i) describe(cur, i);
    }
    st.load_ms += ms(Clock::now() - t0);
    done = std::move(cur);
  }
  const auto t_last = Clock::now();
  insert_block(done);
  st.load_ms += ms(Clock::now() - t_last);
  for (const double t : describe_ms) st.descriptors_ms += t;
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

SphereRequest peer_spheres(const RobotMap& peer) {
  std::vector<int> position(peer.keyframes.empty() ? 0 : peer.keyframes.back().keyframe + 1, -1);
  for (size_t i = 0; i < peer.keyframes.size(); ++i) position[peer.keyframes[i].keyframe] = static_cast<int>(i);
  return [&peer, position = std::move(position)](int keyframe, double r) -> std::optional<Cloud> {
    if (keyframe < 0 || keyframe >= static_cast<int>(position.size()) || position[keyframe] < 0) return std::nullopt;
    return peer.map.sphere(peer.keyframes[position[keyframe]].T_map_sensor.translation(), r);
  };
}

MergeOutcome merge_robot_maps(const RobotMap& own, const RobotMap& peer, const DescriptorBackend& backend,
                              const MergeConfig& config) {
  return merge_maps(own, peer.keyframes, peer_spheres(peer), backend, config);
}

}  // namespace frame
