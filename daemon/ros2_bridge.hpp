// framed next to a ROS 2 SLAM (config `ros2:`, README "Running next to a ROS 2 SLAM").
//
//   in  (input.source: ros2): sensor_msgs/PointCloud2 + nav_msgs/Odometry or
//       geometry_msgs/PoseStamped -> paired by header.stamp -> keyframe by distance/angle
//       -> decoded (transport/ros2/pointcloud2.hpp) -> Daemon::add_keyframe
//   out: every T12 the daemon holds as TransformStamped (parent: this robot's map frame,
//       child: the peer's) in one TFMessage on /tf_static (reliable, transient-local,
//       keep-last 1, as ROS 2's static broadcaster: each message carries them all), and the
//       own map as PointCloud2 every map_period_s.
//
// One participant of its own on ros2.domain_id (transport/ros2/node.hpp). DDS callbacks
// only queue (bounded; the oldest cloud goes first); one worker thread decodes, pairs,
// feeds the daemon and publishes. Every sample is untrusted: what is dropped is counted by
// reason (Ros2BridgeStats) and logged (the first few of each reason, then every 100th).
#pragma once

#include "config/config.hpp"
#include "daemon/daemon.hpp"
#include "transport/ros2/keyframes.hpp"
#include "transport/ros2/node.hpp"
#include "transport/ros2/pointcloud2.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <string>

namespace frame::daemon {

struct Ros2BridgeStats {
  uint64_t clouds_received = 0, poses_received = 0;
  uint64_t paired = 0;
  uint64_t keyframes = 0;              // handed to the daemon
  uint64_t not_moved = 0;              // paired, but too close to the last keyframe
  uint64_t queue_full = 0;             // clouds dropped because the worker was behind
  std::array<uint64_t, 12> cloud_errors{};  // by transport::ros2::CloudError
  std::array<uint64_t, 3> pose_errors{};    // by transport::ros2::PoseError
  uint64_t no_pose = 0;                // no pose within ros2.stamp_tolerance_s
  uint64_t pair_queue_full = 0;        // too many clouds waiting for a pose
  uint64_t rejected = 0;               // the daemon refused the keyframe (add_keyframe threw)
  uint64_t tf_published = 0, maps_published = 0;
  uint64_t publish_faults = 0;
  uint64_t receive_faults = 0;         // the node's (a sample that could not be mapped)
  uint64_t cloud_error(transport::ros2::CloudError e) const { return cloud_errors[static_cast<size_t>(e)]; }
  uint64_t dropped() const;
};

// {robot} and {peer} in a frame name pattern.
std::string expand_frame(const std::string& pattern, const std::string& robot, const std::string& peer = "");

// What the bridge publishes on tf: one TransformStamped a merged (or composed) result.
transport::ros2::TFMessage tf_of(const std::vector<transport::MergeResultMsg>& results, const Ros2Config& c,
                                 const std::string& robot_id);

class Ros2Bridge {
 public:
  // Creates the participant, readers and writers now: a bad backend or interface throws
  // (std::invalid_argument), so framed fails at start.
  Ros2Bridge(Daemon& daemon, const DaemonConfig& config);
  ~Ros2Bridge();
  Ros2Bridge(const Ros2Bridge&) = delete;
  Ros2Bridge& operator=(const Ros2Bridge&) = delete;

  void start();
  void stop();
  Ros2BridgeStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace frame::daemon
