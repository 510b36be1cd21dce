// A read-only participant of a running swarm: what `frame peers`, `frame results` and
// `frame export` see. It listens (statuses, descriptor sets, merge results; the last two
// are transient-local, so a late listener still gets them) and can ask any robot for
// spheres of its map with the daemons' own SubmapRequest protocol.
//
// Export (`frame export merged.pcd`): no full-map message exists, on purpose (a robot's map
// is large, the radio is not). Each robot's map is fetched as spheres of radius R around a
// subset of its keyframes (every keyframe within R/2 of a chosen centre), the spheres are
// put into a reference robot's frame with the swarm's results (direct, inverted or
// composed through other robots), and voxel-merged.
#pragma once

#include "core/common/types.hpp"
#include "daemon/peers.hpp"
#include "daemon/submap_client.hpp"
#include "transport/transport.hpp"

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace frame::daemon {

struct SwarmRobot {
  transport::Status status;       // the last heartbeat (robot_id empty if none seen)
  std::map<uint64_t, double> instances;  // instance -> last seen (steady s): >1 live = collision
  double last_seen = -1.0;
  std::map<int, Pose> keyframes;  // from its descriptor sets
};

class SwarmView {
 public:
  explicit SwarmView(const transport::TransportConfig& config);
  ~SwarmView();
  void start();
  void stop();

  std::map<std::string, SwarmRobot> robots() const;
  std::vector<transport::MergeResultMsg> results() const;
  double now() const;

  // T_ref_robot for every robot reachable from `ref` over the results; ref itself included.
  std::map<std::string, Pose> frames_from(const std::string& ref) const;
  // The robot with the most results about it or by it (ties: smallest id).
  std::string default_reference() const;

  struct FetchStats {
    int spheres = 0, answered = 0;
    size_t bytes = 0;
  };
  // The robot's map (its own frame), as spheres of `radius` around its keyframes.
  Cloud fetch_map(const std::string& robot, double radius, double voxel_m, double timeout_s, FetchStats* stats);

 private:
  transport::TransportConfig config_;
  std::unique_ptr<transport::Transport> transport_;
  std::unique_ptr<SubmapClient> client_;
  mutable std::mutex mutex_;
  std::map<std::string, SwarmRobot> robots_;
  std::map<std::pair<std::string, std::string>, transport::MergeResultMsg> results_;
  double t0_;
};

// Keyframes chosen as sphere centres so that every keyframe is within `spacing` of one.
std::vector<int> cover_keyframes(const std::map<int, Pose>& keyframes, double spacing);

}  // namespace frame::daemon
