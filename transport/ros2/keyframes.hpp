// From a ROS 2 SLAM's stream to FRAME keyframes. Pure: no DDS, no threads, no clock (the
// stamps are the messages' header.stamp).
//
//   PosePairer: a cloud and a pose (nav_msgs/Odometry or geometry_msgs/PoseStamped) belong
//     together when their stamps differ by at most `tolerance_s`. Either may arrive first:
//     poses are kept for a while, clouds wait (bounded) for their pose.
//   KeyframeSelector: a paired cloud becomes a keyframe when the robot moved or turned
//     enough since the last keyframe (FRAME needs places, not every 100 ms scan).
//   to_sensor_frame: a registered cloud (map frame: LIO-SAM, FAST-LIO) is brought back to
//     the sensor frame at its pose, which is what the daemon's descriptor expects.
#pragma once

#include "core/common/types.hpp"
#include "transport/ros2/ros2_msgs.hpp"

#include <cmath>
#include <cstdint>
#include <deque>
#include <optional>
#include <utility>
#include <vector>

namespace frame::transport::ros2 {

// A pose message as a rigid transform, or why it is not one.
enum class PoseError { none, not_finite, bad_quaternion };
const char* to_string(PoseError e);
// |q| must be within this of 1: a sender's rounding is normalised away, anything else is not
// a rotation.
constexpr double kQuaternionNormTolerance = 1e-3;
PoseError to_pose(const PoseMsg& m, Pose& out);
PoseMsg from_pose(const Pose& T);

struct PairingConfig {
  double tolerance_s = 0.01;  // |cloud stamp - pose stamp| at most this (s)
  double pose_memory_s = 2.0; // poses older than the newest minus this are forgotten (s)
  size_t max_poses = 4096;    // and at most this many are kept (a 400 Hz odometry over 10 s)
  size_t max_waiting_clouds = 4;  // clouds waiting for their pose (the oldest goes first)
};

enum class PairDrop {
  no_pose,      // no pose within the tolerance, and none can come any more
  queue_full,   // too many clouds waiting for a pose: the oldest was dropped
  count
};
const char* to_string(PairDrop d);

// T: what a cloud is for the caller (the message itself: it is decoded only when it becomes
// a keyframe). Poses are assumed to arrive in stamp order (one odometry publisher); one that
// arrives late is still used.
template <class T>
class PosePairer {
 public:
  struct Pair {
    double stamp;    // the cloud's
    Pose pose;       // T_map_child of the nearest pose
    T cloud;
  };

  explicit PosePairer(PairingConfig c = {}) : c_(c) {}

  // The pairs ready now (this cloud's, or nothing yet).
  std::vector<Pair> add_cloud(double stamp, T cloud) {
    std::vector<Pair> out;
    if (auto p = nearest(stamp)) {
      out.push_back({stamp, *p, std::move(cloud)});
      return out;
    }
    if (!poses_.empty() && poses_.back().first > stamp + c_.tolerance_s) {
      ++drops_[static_cast<size_t>(PairDrop::no_pose)];  // every later pose is later still
      return out;
    }
    if (waiting_.size() >= c_.max_waiting_clouds) {
      waiting_.pop_front();
      ++drops_[static_cast<size_t>(PairDrop::queue_full)];
    }
    waiting_.emplace_back(stamp, std::move(cloud));
    return out;
  }

  std::vector<Pair> add_pose(double stamp, const Pose& pose) {
    // Sorted insert (nearly always at the back).
    auto it = poses_.end();
    while (it != poses_.begin() && std::prev(it)->first > stamp) --it;
    poses_.insert(it, {stamp, pose});
    const double newest = poses_.back().first;
    while (poses_.size() > c_.max_poses || (poses_.size() > 1 && poses_.front().first < newest - c_.pose_memory_s))
      poses_.pop_front();
    std::vector<Pair> out;
    for (auto w = waiting_.begin(); w != waiting_.end();) {
      if (auto p = nearest(w->first)) {
        out.push_back({w->first, *p, std::move(w->second)});
        w = waiting_.erase(w);
      } else if (newest > w->first + c_.tolerance_s) {
        ++drops_[static_cast<size_t>(PairDrop::no_pose)];
        w = waiting_.erase(w);
      } else {
        ++w;
      }
    }
    return out;
  }

  uint64_t dropped(PairDrop d) const { return drops_[static_cast<size_t>(d)]; }
  size_t waiting() const { return waiting_.size(); }

 private:
  std::optional<Pose> nearest(double stamp) const {
    const std::pair<double, Pose>* best = nullptr;
    double best_dt = c_.tolerance_s;
    for (auto it = poses_.rbegin(); it != poses_.rend(); ++it) {
      const double dt = std::abs(it->first - stamp);
      if (dt <= best_dt) {
        best_dt = dt;
        best = &*it;
      }
      if (it->first < stamp - c_.tolerance_s) break;
    }
    if (!best) return std::nullopt;
    return best->second;
  }

  PairingConfig c_;
  std::deque<std::pair<double, Pose>> poses_;
  std::deque<std::pair<double, T>> waiting_;
  uint64_t drops_[static_cast<size_t>(PairDrop::count)] = {};
};

struct KeyframeThresholds {
  double min_distance_m = 1.0;  // moved at least this far since the last keyframe, or
  double min_angle_deg = 15.0;  // turned at least this much (FRAME's sequences: ~1 m)
};

class KeyframeSelector {
 public:
  explicit KeyframeSelector(KeyframeThresholds t = {}) : t_(t) {}
  // True for the first pose and for every pose far enough from the last keyframe.
  bool due(const Pose& T_map_sensor) const;
  // This pose is now the last keyframe (once its cloud was taken: a cloud that could not be
  // read does not move the reference).
  void taken(const Pose& T_map_sensor) { last_ = T_map_sensor; }
  // due(), then taken() when it is.
  bool accept(const Pose& T_map_sensor) {
    if (!due(T_map_sensor)) return false;
    taken(T_map_sensor);
    return true;
  }
  // Forgets the last keyframe (the next pose is accepted), e.g. when the SLAM restarts.
  void reset() { last_.reset(); }

 private:
  KeyframeThresholds t_;
  std::optional<Pose> last_;
};

// Where the SLAM's cloud is expressed.
enum class CloudFrame {
  sensor,  // the odometry's child frame: the points are a scan as taken
  map,     // the odometry's parent frame: a registered (deskewed, transformed) scan
};

// p_sensor = T_map_sensor^-1 * p_map, in place.
void to_sensor_frame(Cloud& points, const Pose& T_map_sensor);

}  // namespace frame::transport::ros2
