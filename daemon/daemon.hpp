// The FRAME daemon: one robot's side of the swarm, built on the core merge engine.
//
//   keyframes (replay | frame/keyframes | add_keyframe) --> ingest thread:
//       descriptor (DescriptorBackend) + voxel map + own descriptor list
//   heartbeat thread (every 50 ms, and at once for a full batch or a peer's descriptors):
//       Status heartbeat, DescriptorBatch when batch_size is
//       reached or the batch period passed, peer liveness, merge triggers, composition.
//       Nothing heavy runs here, so a peer never sees this robot go silent under load.
//   sphere thread (daemon/sphere_server.hpp): the peers' SubmapRequests, one bounded queue
//       a requester served in turn, radius clamped, thinned, chunked, checksummed
//   merge workers (daemon.merge_workers): merge_maps(own snapshot, peer descriptors, sphere
//       request over DDS) -> MergeResultMsg (replaced only by a better one). Each works
//       with one peer; a peer that answers no sphere costs one request's timeout.
//   persist thread: state_dir/results.json, atomically, when something changed.
//
// Every message is validated (transport/validate.hpp) and its speaker checked
// (daemon/identity.hpp) before anything is stored; what is dropped is counted by message
// kind and reason. The core library has no threads: these are the daemon's. Transport
// callbacks only validate, store and queue.
#pragma once

#include "config/config.hpp"
#include "core/descriptor/descriptor.hpp"
#include "core/pipeline/merge.hpp"
#include "daemon/peers.hpp"
#include "transport/transport.hpp"

#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace frame::daemon {

// Event-to-T12 of one merge, phase by phase (ms). The event is the peer's first message;
// discovery and descriptors precede the trigger, latency_ms = queue + spheres + compute.
struct MergeBreakdown {
  double discovery_ms = 0.0;    // this daemon's start -> the peer's first message
  double descriptors_ms = 0.0;  // the peer's first message -> the merge's trigger (enough keyframes)
  double queue_ms = 0.0;        // trigger -> a merge worker starts it
  double spheres_ms = 0.0;      // inside merge_maps, waiting for the peer's sphere replies
  double compute_ms = 0.0;      // merge_maps minus spheres_ms
};

// One merge of the daemon's, as reported (results.json, logs, benchmarks).
struct MergeRecord {
  transport::MergeResultMsg result;  // what was (or would have been) published
  bool published = false;            // false: not better than the current one
  std::string trigger;               // discovery | growth | retry
  double latency_ms = 0.0;           // trigger -> result (queueing + merge + sphere requests)
  double merge_ms = 0.0;             // merge_maps alone
  MergeBreakdown breakdown;          // where the time from this daemon's start to the result went
  size_t descriptor_bytes = 0;       // wire bytes of the peer's descriptor sets so far
  size_t submap_bytes = 0;           // wire bytes of the sphere replies of this merge
  size_t own_keyframes = 0, peer_keyframes = 0;
  size_t own_map_points = 0;
  size_t peer_map_points = 0;        // from the peer's Status
  int sphere_requests = 0, sphere_answered = 0;
  std::string reason;                // describe(decision): one line for logs
  std::optional<Decision> decision;  // why accepted or refused (not kept across a restart)
};

// Why a received message was not used. Counted per message kind in DaemonStats::dropped.
enum class MessageKind { descriptors, status, submap_request, submap_chunk, merge_result, keyframe, count };
enum class DropReason {
  invalid,        // failed transport::validate (size, range, finiteness, rigid pose)
  not_in_swarm,   // the id is not in swarm.robots
  impostor,       // another participant holds the id it speaks as
  own_id,         // speaks as this robot from another participant
  wrong_dims,     // descriptor q/w sizes differ from the own backend's
  unknown_robot,  // a result about a robot nobody has heard of (kept aside until it is)
  queue_full,     // too many sphere requesters queued already
  count
};
const char* to_string(MessageKind k);
const char* to_string(DropReason r);
using DropCounts = std::array<std::array<uint64_t, static_cast<size_t>(DropReason::count)>,
                              static_cast<size_t>(MessageKind::count)>;

struct DaemonStats {
  size_t keyframes = 0;
  size_t map_points = 0;
  size_t queued_keyframes = 0;
  uint64_t keyframes_rejected = 0;     // a pose that is no rigid motion, or malformed points
  uint64_t descriptor_bytes_sent = 0;
  uint64_t submap_bytes_sent = 0;      // sphere replies served to peers
  uint64_t submap_bytes_received = 0;
  uint64_t sphere_requests_served = 0;
  uint64_t merges = 0;
  uint64_t results_published = 0;
  DropCounts dropped{};                // [MessageKind][DropReason]
  uint64_t sphere_requests_coalesced = 0;  // an identical request was queued already
  uint64_t sphere_requests_replaced = 0;   // a requester's full queue dropped its oldest
  uint64_t sphere_radius_clamped = 0;      // asked for more than daemon.max_sphere_radius_m
  uint64_t merge_faults = 0;               // a merge that threw (logged; retried on growth)
  uint64_t merges_given_up = 0;            // first merges given up for waiting peers (PeerTable::should_give_up)
  uint64_t transport_handler_faults = 0;   // a handler that threw on the delivery thread
  uint64_t transport_dropped = 0;          // deliveries dropped by the transport's bounded queue
  uint64_t security_identity_mismatch = 0; // secured: a sample naming another robot than the
                                           // partition (certificate) it came from
  uint64_t silent_participants = 0;        // participants DDS reported that sent nothing for
                                           // three peer timeouts (daemon/silent_participants.hpp)

  uint64_t dropped_total() const;
  uint64_t dropped_of(MessageKind k, DropReason r) const {
    return dropped[static_cast<size_t>(k)][static_cast<size_t>(r)];
  }
  // Restart without loss: what was read back from state_dir at construction.
  size_t restored_keyframes = 0;        // from keyframes.bin (the replay resumes after them)
  size_t restored_map_points = 0;
  size_t restored_results = 0;          // from results.json, published again
  size_t restored_merges = 0;           // merge history records from results.json
  uint64_t state_files_moved_aside = 0; // corrupt, truncated or another robot's: not trusted
  uint64_t snapshots_saved = 0;         // keyframes.bin writes (only when keyframes changed)
  uint64_t snapshot_bytes = 0;          // size of the last one
  double snapshot_save_ms = 0.0;        // copy + encode + write + fsync of the last one
};

class Daemon {
 public:
  // Throws std::invalid_argument for an unknown descriptor backend.
  Daemon(DaemonConfig config, std::unique_ptr<transport::Transport> transport);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  void start();
  // Stops the threads and the transport. A merge in progress ends at its next step
  // (MergeCancelled: before a candidate, a confirmation or the refinement) and publishes
  // nothing; returns within a fraction of a second plus that step.
  void stop();

  // The library input: a keyframe scan (sensor frame) at its pose in the own map frame.
  // Queued; the descriptor is computed on the ingest thread. Thread-safe.
  // `sensor` null: estimated from the first scan.
  // Throws std::invalid_argument for a pose that is not finite or not a rigid motion.
  void add_keyframe(Cloud scan, const Pose& T_map_sensor, double stamp = 0.0, const SensorInfo* sensor = nullptr);

  // Blocks until every queued keyframe is in the map (tests, replay end). False on timeout.
  bool wait_ingested(double timeout_s) const;

  const DaemonConfig& config() const { return config_; }
  uint64_t instance() const { return instance_; }
  DaemonStats stats() const;
  std::vector<PeerInfo> peers() const;                     // without their descriptors
  std::vector<transport::MergeResultMsg> results() const;  // own current results, by peer
  std::vector<MergeRecord> merge_log() const;              // every merge finished, in order
  std::vector<transport::MergeResultMsg> swarm_results() const;  // everything seen on the bus
  Cloud map_points() const;  // the own map (map frame, daemon.map_voxel_m): the ROS 2 bridge's map

  // Called on the merge thread after every merge (published or not). Set before start().
  void set_on_merge(std::function<void(const MergeRecord&)> f);

  // The JSON written to state_dir/results.json (also `framed --print-state`).
  std::string state_json() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  DaemonConfig config_;
  uint64_t instance_;
};

}  // namespace frame::daemon
