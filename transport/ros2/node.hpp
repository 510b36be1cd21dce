// A ROS 2 "node" without ROS: one DDS participant of its own (Fast DDS or Cyclone DDS) on
// the ROS 2 domain, with readers and writers of the ROS 2 types under ROS 2's names
// (ros2_msgs.hpp). Used by the daemon's bridge (daemon/ros2_bridge.hpp) and by the tests'
// SLAM stand-in, so that both speak through the same IDL.
//
// THE NETWORK RULE: bound to `interfaces` (default loopback) as the FRAME transports are.
// Callbacks run on the vendor's receive thread: they must be quick (queue, not compute) and
// no exception leaves them (the node catches it and counts it as a receive fault).
// Received samples are untrusted: the node only maps them; the caller validates.
#pragma once

#include "transport/ros2/ros2_msgs.hpp"

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace frame::transport::ros2 {

struct NodeConfig {
  std::string backend = "fastdds";       // fastdds | cyclonedds
  int domain_id = 0;                     // ROS_DOMAIN_ID
  std::vector<std::string> interfaces;   // empty: lo
  std::string name = "frame";            // participant name (what discovery tools show)
  bool shared_memory = true;             // network.shared_memory (transport/README.md, "Monitoring")
};

struct NodeCounters {
  uint64_t receive_faults = 0;  // a sample that could not be mapped, or a callback that threw
  uint64_t implausible = 0;     // a payload refused before decoding (claims beyond its size)
};

class Node {
 public:
  virtual ~Node() = default;
  virtual std::string backend() const = 0;

  // Readers. Topics are DDS names ("rt/..."); each call adds one reader.
  virtual void subscribe(const std::string& topic, const Qos& qos, std::function<void(PointCloud2&&)> cb) = 0;
  virtual void subscribe(const std::string& topic, const Qos& qos, std::function<void(Odometry&&)> cb) = 0;
  virtual void subscribe(const std::string& topic, const Qos& qos, std::function<void(PoseStamped&&)> cb) = 0;
  virtual void subscribe(const std::string& topic, const Qos& qos, std::function<void(TFMessage&&)> cb) = 0;

  // Writers: advertise once, then publish on that topic. Throws std::runtime_error when the
  // writer cannot be created or a write fails; publishing on a topic not advertised with
  // that type throws std::logic_error.
  virtual void advertise_cloud(const std::string& topic, const Qos& qos) = 0;
  virtual void advertise_odometry(const std::string& topic, const Qos& qos) = 0;
  virtual void advertise_pose(const std::string& topic, const Qos& qos) = 0;
  virtual void advertise_tf(const std::string& topic, const Qos& qos) = 0;
  virtual void publish(const std::string& topic, const PointCloud2& m) = 0;
  virtual void publish(const std::string& topic, const Odometry& m) = 0;
  virtual void publish(const std::string& topic, const PoseStamped& m) = 0;
  virtual void publish(const std::string& topic, const TFMessage& m) = 0;

  // Remote readers matched by this topic's writer (tests wait for a subscriber).
  virtual int matched_readers(const std::string& topic) const = 0;
  // Remote writers matched by this topic's readers.
  virtual int matched_writers(const std::string& topic) const = 0;

  virtual NodeCounters counters() const = 0;
};

// Throws std::invalid_argument for an unknown or unbuilt backend or a bad interface,
// std::runtime_error when the participant cannot be created.
std::unique_ptr<Node> make_node(const NodeConfig& config);

// Which backends this build has.
bool have_backend(const std::string& backend);

// The DDS type names a backend's generated code registers, in the order PointCloud2,
// Odometry, PoseStamped, TFMessage (what a ROS 2 peer must see: ros2_msgs.hpp's kType*).
// Throws std::invalid_argument for a backend that is not built.
std::vector<std::string> registered_type_names(const std::string& backend);

}  // namespace frame::transport::ros2
