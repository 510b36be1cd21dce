// The serving side of the sphere protocol: the peers' SubmapRequests, answered from the
// own map on a thread of its own, so that heavy replies never delay a heartbeat or a merge.
// Requests wait in one bounded queue a requester, served in turn (sphere_queue.hpp); the
// radius is clamped, every reply is thinned to the resolution the requester registers at
// and bounded in points, identical requests share one cut, and the reply is chunked and
// checksummed (transport/submap_codec.hpp). Who may ask is decided before submit().
#pragma once

#include "core/common/types.hpp"
#include "core/pipeline/merge.hpp"
#include "daemon/sphere_queue.hpp"
#include "transport/transport.hpp"

#include <spdlog/logger.h>

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>

namespace frame::daemon {

struct SphereServerParams {
  float max_radius_m = 30.0f;   // daemon.max_sphere_radius_m
  double map_voxel_m = 0.1;     // the own map's voxel: replies are never finer
  double thin_voxel_m = 0.25;   // replies are thinned to this (the requester's sphere.voxel_m)
  // A reply wider than the merge's sphere.r is its refinement sphere (sphere.refine_r), which
  // the requester registers at sphere.refine_voxel_m: sent at that voxel, a quarter of the
  // points (on balm 57k -> about 15k points, the largest part of a merge's bytes).
  double wide_radius_m = 10.0;  // merge sphere.r
  double wide_voxel_m = 0.5;    // merge sphere.refine_voxel_m
  size_t max_points = 200000;   // daemon.submap_max_points: coarser voxels until it fits
  SphereQueuePolicy queue;
};

// The reply policy a merge config implies (voxels and radii; the other fields default).
SphereServerParams reply_params(const MergeConfig& merge);

// A reply's points: thinned to params.thin_voxel_m (wide_voxel_m above wide_radius_m) when
// coarser than the map's voxel, then 1.5x coarser until at most params.max_points remain.
// voxel_m is what they were thinned to (the codec quantises relative to it).
struct ThinnedSphere {
  Cloud points;
  double voxel_m = 0.0;
};
ThinnedSphere thin_reply(Cloud points, double radius, const SphereServerParams& params);

// `frame merge`'s peer: answers sphere requests from a recorded robot's map (its points within
// r of the keyframe, as the offline merge does), and adds to *bytes what the peer's daemon
// would send for each: thin_reply, then transport::submap_wire_bytes with the keyframe's w.
SphereRequest counted_peer(const RobotMap& peer, const SphereServerParams& params, size_t* bytes);

struct SphereServerCounters {
  uint64_t served = 0;
  uint64_t bytes_sent = 0;       // wire bytes of the replies
  uint64_t coalesced = 0;        // an identical request was queued already
  uint64_t replaced = 0;         // a requester's full queue dropped its oldest
  uint64_t radius_clamped = 0;   // asked for more than max_radius_m
  uint64_t unknown_keyframe = 0; // asked for a keyframe the map does not have (answered empty)
};

// The own map as the server sees it: the number of keyframes (a grown map cuts anew), the
// points within r of keyframe k's position (nullopt when there is no keyframe k), and k's w,
// sent with its sphere (transport/descriptor_wire.hpp; empty function or vector: none).
struct SphereSource {
  std::function<size_t()> keyframes;
  std::function<std::optional<std::pair<Eigen::Vector3d, Cloud>>(int keyframe, float radius)> cut;
  std::function<std::vector<float>(int keyframe)> w;
};

class SphereServer {
 public:
  using Publish = std::function<void(const transport::SubmapChunk&)>;
  SphereServer(SphereServerParams params, SphereSource source, Publish publish,
               std::shared_ptr<spdlog::logger> log);
  ~SphereServer();
  SphereServer(const SphereServer&) = delete;
  SphereServer& operator=(const SphereServer&) = delete;

  void start();
  void stop();  // drops what is queued; returns once the request being served is sent

  // Queues a request (thread-safe, cheap: for transport threads).
  Enqueue submit(const transport::SubmapRequest& r);

  SphereServerCounters counters() const;

 private:
  struct Cut {
    int keyframe = -1;
    float radius = 0.0f;
    size_t map_keyframes = 0;
    Eigen::Vector3d center = Eigen::Vector3d::Zero();
    Cloud points;
    double voxel_m = 0.0;
  };
  void run();
  void serve(transport::SubmapRequest r);
  const Cut& cut(int keyframe, float radius);

  const SphereServerParams params_;
  const SphereSource source_;
  const Publish publish_;
  std::shared_ptr<spdlog::logger> log_;

  mutable std::mutex mutex_;
  std::condition_variable cv_;
  SphereRequestQueue queue_;
  SphereServerCounters counters_;
  bool running_ = false;
  std::thread thread_;
  std::deque<Cut> cache_;  // the serving thread's only
};

}  // namespace frame::daemon
