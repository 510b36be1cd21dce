// One robot's configuration: the YAML file `framed --config FILE` (and `frame merge
// --config FILE`) reads. Strict: an unknown key or a bad value is an error that names the
// file, the key and the reason. The built-in defaults equal config/defaults.yaml (tested)
// and are documented in config/SCHEMA.md.
#pragma once

#include "core/pipeline/merge.hpp"
#include "transport/transport.hpp"

#include <stdexcept>
#include <string>

namespace frame {

// "FILE: KEY: REASON" — what went wrong and where.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& file, const std::string& key, const std::string& reason);
  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string file_, key_, reason_;
};

// Where keyframes come from.
struct InputConfig {
  std::string source = "api";  // "replay" | "dds" | "api" | "ros2"
  // replay: a sequence directory (core/io/sequence.hpp) played at `rate_hz` keyframes/s.
  std::string sequence;
  double rate_hz = 2.0;
  size_t first = 0;            // keyframe range [first, last) of the sequence
  size_t last = SIZE_MAX;      // "end" in YAML
  // dds: the topic frame/keyframes, filtered by this robot's id.
  // ros2: a ROS 2 SLAM's cloud and pose topics (Ros2Config; needs ros2.enabled).
};

// Next to a ROS 2 SLAM (daemon/ros2_bridge.hpp, README "Running next to a ROS 2 SLAM"): a
// participant of its own on the ROS 2 domain, bound to network.interfaces. Topic names are
// ROS names ("/tf_static"; on DDS "rt/tf_static"). Frame names may hold {robot} (this
// robot's id) and, for peer_map_frame, {peer}.
struct Ros2Config {
  bool enabled = false;                   // run the bridge (tf and map out; input if source: ros2)
  std::string backend = "fastdds";        // fastdds | cyclonedds (independent of network.backend)
  int domain_id = 0;                      // ROS_DOMAIN_ID of the SLAM
  // Input (input.source: ros2).
  std::string cloud_topic = "/cloud_registered";
  bool cloud_reliable = false;            // a reliable reader never matches a best-effort writer
  std::string cloud_frame = "map";        // map: registered cloud (LIO-SAM, FAST-LIO) | sensor
  std::string pose_topic = "/Odometry";
  std::string pose_type = "odometry";     // odometry (nav_msgs/Odometry) | pose_stamped
  bool pose_reliable = false;
  double stamp_tolerance_s = 0.01;        // a cloud and a pose pair when their stamps differ by <= this
  double keyframe_distance_m = 1.0;       // a keyframe when moved this far since the last one,
  double keyframe_angle_deg = 15.0;       // or turned this much
  int max_cloud_points = 4194304;         // a cloud claiming more is dropped (too_many_points)
  // Output.
  std::string map_frame = "{robot}/map";  // this robot's map frame (tf parent, merged map frame)
  std::string peer_map_frame = "{peer}/map";  // a peer's map frame (tf child)
  std::string tf_topic = "/tf_static";    // TFMessage, reliable, transient-local, keep-last 1; "" = off
  std::string map_topic = "/frame/map";   // PointCloud2 of the own map; "" = off
  double map_period_s = 5.0;              // the map is published this often (s)
  double map_voxel_m = 0.5;               // and thinned to this voxel (m)
};

// The daemon's own behaviour (what is not the merge engine's).
struct DaemonParams {
  double map_voxel_m = 0.1;           // voxel of the accumulated own map
  int batch_size = 10;                // keyframe descriptors a DescriptorBatch carries
  double batch_period_s = 1.0;        // a partial batch is flushed after this long
  double status_period_s = 1.0;       // heartbeat period
  double peer_timeout_s = 10.0;       // no status for this long: the peer is lost
  int min_keyframes = 5;              // both sides need this many before a first merge
  double remerge_growth = 0.25;       // merge again when a map grew by this fraction
  double submap_timeout_s = 2.0;      // one attempt of a sphere request
  int submap_retries = 2;             // attempts after the first
  int submap_max_points = 200000;     // a reply is bounded: larger spheres are thinned
  double submap_voxel_m = 0.0;        // replies are thinned to this voxel; 0 = sphere.voxel_m
                                      // (the requester downsamples to it anyway)
  bool compose = true;                // publish results composed through a third robot
  // Merge bookkeeping timers (PeerPolicy).
  double retry_unanswered_s = 10.0;   // a merge whose peer answered no sphere is retried after
  double refresh_s = 10.0;            // with no merged result yet, merge again after this long
  // Bounded work.
  int merge_workers = 2;              // merges run at once, each with another peer: a silent
                                      // peer holds one worker, not every merge
  double max_sphere_radius_m = 30.0;  // a sphere request's radius is clamped to this (m):
                                      // the merge asks for r = 10 and refine_r = 25 m
  int sphere_queue_per_requester = 4; // sphere requests queued a requester (oldest dropped)
};


struct DaemonConfig {
  std::string robot_id = "robot";
  transport::TransportConfig transport;  // backend, domain_id, interfaces, peers, ...
  InputConfig input;
  Ros2Config ros2;
  DaemonParams daemon;
  MergeConfig merge;                     // descriptor, candidates, sphere, coarse, gicp, verify
  std::string state_dir;                 // empty: no persisted state
  std::string log_level = "info";        // trace debug info warn error critical off
};

// Parses a YAML document. `file` names it in errors. Relative paths in it (input.sequence,
// state_dir) are resolved against `base_dir` when that is not empty.
DaemonConfig parse_config(const std::string& yaml, const std::string& file,
                          const std::string& base_dir = "");

// Reads and parses a file; relative paths resolve against the file's directory.
DaemonConfig load_config(const std::string& path);

// The merge engine's part only (what `frame merge --config FILE` uses). The file may be a
// full robot config: only `descriptor`, `candidates`, `sphere`, `coarse`, `gicp` and
// `verify` are taken, but every key is still checked.
MergeConfig load_merge_config(const std::string& path);

// The YAML text of a config, every key written (round-trips through parse_config).
std::string to_yaml(const DaemonConfig& config);

// Field-by-field equality (used to test that defaults.yaml equals the built-in defaults).
bool same_config(const DaemonConfig& a, const DaemonConfig& b, std::string* first_difference);

}  // namespace frame
