// The ROS 2 messages FRAME exchanges with a ROS 2 system, as plain C++ (idl/ros2/ros2_msgs.idl
// is their wire form; each vendor's node maps them). Also ROS 2's names on DDS: the topic
// prefix and the type names, which a ROS 2 node must see exactly to match.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace frame::transport::ros2 {

// ---- ROS 2's DDS naming (rmw: topic "rt/" + ROS name, type <pkg>::msg::dds_::<Name>_) ----

// A ROS topic "/tf_static" or "tf_static" is the DDS topic "rt/tf_static" (ROS topics are
// absolute here: FRAME has no node namespace).
std::string dds_topic(const std::string& ros_topic);

constexpr const char* kTypePointCloud2 = "sensor_msgs::msg::dds_::PointCloud2_";
constexpr const char* kTypeOdometry = "nav_msgs::msg::dds_::Odometry_";
constexpr const char* kTypePoseStamped = "geometry_msgs::msg::dds_::PoseStamped_";
constexpr const char* kTypeTFMessage = "tf2_msgs::msg::dds_::TFMessage_";

// ---- messages -----------------------------------------------------------------------------

struct Time {  // builtin_interfaces/msg/Time
  int32_t sec = 0;
  uint32_t nanosec = 0;
};
double to_seconds(const Time& t);
// Seconds -> Time (nanosec in [0, 1e9)); a stamp that does not fit int32 seconds is clamped.
Time from_seconds(double s);

struct Header {  // std_msgs/msg/Header
  Time stamp;
  std::string frame_id;
};

// sensor_msgs/msg/PointField datatype constants.
enum class PointFieldType : uint8_t { int8 = 1, uint8 = 2, int16 = 3, uint16 = 4, int32 = 5, uint32 = 6, float32 = 7, float64 = 8 };

struct PointField {  // sensor_msgs/msg/PointField
  std::string name;
  uint32_t offset = 0;
  uint8_t datatype = 0;
  uint32_t count = 1;
};

struct PointCloud2 {  // sensor_msgs/msg/PointCloud2
  Header header;
  uint32_t height = 1;
  uint32_t width = 0;
  std::vector<PointField> fields;
  bool is_bigendian = false;
  uint32_t point_step = 0;
  uint32_t row_step = 0;
  std::vector<uint8_t> data;
  bool is_dense = false;
};

struct Vec3 {  // geometry_msgs/msg/Point, Vector3
  double x = 0, y = 0, z = 0;
};
struct Quat {  // geometry_msgs/msg/Quaternion
  double x = 0, y = 0, z = 0, w = 1;
};
struct PoseMsg {  // geometry_msgs/msg/Pose
  Vec3 position;
  Quat orientation;
};

struct PoseStamped {  // geometry_msgs/msg/PoseStamped
  Header header;
  PoseMsg pose;
};

struct Odometry {  // nav_msgs/msg/Odometry (the twist is carried, not used)
  Header header;
  std::string child_frame_id;
  PoseMsg pose;
  std::array<double, 36> pose_covariance{};
  Vec3 linear, angular;
  std::array<double, 36> twist_covariance{};
};

struct TransformStamped {  // geometry_msgs/msg/TransformStamped
  Header header;             // frame_id: the parent
  std::string child_frame_id;
  Vec3 translation;
  Quat rotation;
};

struct TFMessage {  // tf2_msgs/msg/TFMessage
  std::vector<TransformStamped> transforms;
};

// ---- QoS --------------------------------------------------------------------------------

// What a ROS 2 endpoint is created with. A reliable reader never matches a best-effort
// writer (sensor data is often best-effort: rclcpp's SensorDataQoS), so the config says it
// per topic.
struct Qos {
  bool reliable = false;
  bool transient_local = false;
  int depth = 5;  // keep-last
};
// ROS 2's static broadcaster (tf2_ros::StaticTransformBroadcaster): reliable,
// transient-local, keep-last 1 (a late RViz still gets every static transform).
inline Qos tf_static_qos() { return {true, true, 1}; }

}  // namespace frame::transport::ros2
