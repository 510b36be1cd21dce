// What the daemon knows about the other robots, and the decisions taken from it: is a peer
// compatible, has its id collided, is it lost, is a merge due, is a new result better.
// Plain data and pure functions (no threads, no transport): the daemon holds one PeerTable
// under its mutex, and the unit tests drive it directly.
#pragma once

#include "core/common/types.hpp"
#include "transport/transport.hpp"

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace frame::daemon {

// Where a peer stands. Only Active peers are merged with.
enum class PeerState { Active, Incompatible, Collided, Lost };
const char* to_string(PeerState s);

struct PeerInfo {
  std::string robot_id;
  std::string version;              // from its Status ("" until one arrives)
  std::string backend;              // descriptor backend, from Status or DescriptorBatch
  uint64_t instance = 0;
  uint64_t map_points = 0;
  uint32_t status_keyframes = 0;    // what its heartbeat says it has
  PeerState state = PeerState::Active;
  std::string reason;               // why it is not Active
  double last_seen = -1.0;          // steady seconds of the last message, -1 never
  double first_seen = -1.0;         // steady seconds of the first message (event-to-T12 breakdown)
  std::map<int, KeyframeDescriptor> descriptors;  // by keyframe index
  uint64_t descriptor_bytes = 0;    // wire bytes of its descriptor batches received

  // Merge bookkeeping.
  bool in_flight = false;
  int merges = 0;                   // attempts finished
  size_t merged_own_keyframes = 0;  // sizes at the last attempt
  size_t merged_peer_keyframes = 0;
  double last_attempt = -1.0;
  bool last_attempt_unanswered = false;  // every sphere request of it timed out
  bool has_merged = false;          // a direct merged result with it exists
  double trigger_time = -1.0;       // when the pending merge was triggered (latency)
  std::string trigger;              // "discovery" | "growth" | "refresh" | "retry"
  double attempt_started = -1.0;    // a worker runs it since (in_flight alone: queued)
  int given_up = 0;                 // attempts given up in a row (PeerTable::should_give_up)
  double last_given_up = -1.0;
  // The expected value of a first merge: the smallest distance of a peer q to an own q
  // (the best candidate's) against the own map of the last scoring; -1 not scored. Kept
  // while the first merge is pending (PeerTable::next_merge, should_give_up).
  float retrieval_distance = -1.0f;
  float attempt_distance = -1.0f;   // retrieval_distance when the running attempt started
};

// The tunable parts of the decisions (from DaemonParams).
struct PeerPolicy {
  int min_keyframes = 5;
  double remerge_growth = 0.25;
  double peer_timeout_s = 10.0;
  double retry_unanswered_s = 10.0;  // a merge whose peer never answered is retried after
  // Without a merged result yet, a map that grew less than remerge_growth (the end of an
  // exploration) is still merged again after this long, so that the final maps get a try.
  double refresh_s = 10.0;
  // Giving up a first merge that holds a worker (PeerTable::should_give_up). The budget of
  // an attempt is give_up_after_s * 2^(attempts given up in a row). Only a clearly likelier
  // attempt takes the worker, so the budget guards against thrashing, not against losing
  // a merge about to succeed: 0.5 s, about the compute of one successful merge on a quiet
  // machine, so that a likelier merge queued just after waits little longer. Doubling
  // makes every budget exceed any merge's duration after a few give-ups, and max_give_ups
  // bounds them outright, so that a merge that would succeed is delayed, never lost.
  double give_up_after_s = 0.5;
  int max_give_ups = 4;
  // A retrieval distance is clearly better than another when it is at most this fraction
  // of it and smaller by at least this much: two scorings of places alike differ by a few
  // per cent, and a give-up throws away the work done. In the simulated swarm a peer
  // overlapping the own keyframes scores 0.004-0.005, one that does not 0.3-1.1.
  double give_up_distance_ratio = 0.9;
  float give_up_distance_margin = 0.05f;
};

// What changed about a peer, for the daemon to log: the kind decides the severity, the
// text is the log line. Returned once a change, not at every message.
enum class PeerEventKind {
  none,
  discovered,             // first message of a robot
  restarted,              // a new instance after the old one went quiet (descriptors reset)
  back,                   // a lost peer speaks again
  lost,                   // silent for peer_timeout_s
  own_id_collision,       // another process uses our id (a config error)
  id_collision,           // two live processes use the peer's id: not merged with
  id_collision_resolved,  // one process again
  incompatible_version,   // another major version
  incompatible_backend,   // another descriptor backend: descriptors are not comparable
};
const char* to_string(PeerEventKind k);

struct PeerEvent {
  PeerEventKind kind = PeerEventKind::none;
  std::string text;
  explicit operator bool() const { return kind != PeerEventKind::none; }
  // Errors need an operator (collisions, incompatibility); the rest is information.
  bool is_error() const {
    return kind == PeerEventKind::own_id_collision || kind == PeerEventKind::id_collision ||
           kind == PeerEventKind::incompatible_version || kind == PeerEventKind::incompatible_backend;
  }
  bool is_warning() const { return kind == PeerEventKind::lost; }
};

// Which of a peer's n keyframes (in keyframe order) score its retrieval distance: all up
// to kMaxRetrievalQueries, else the newest half of that (where a growing map's new overlap
// is) and the rest spread evenly over the older ones. Bounded so that scoring a peer of
// 10,000 keyframes stays a few milliseconds (one knn is ~10 us at 4096 own keyframes,
// core/index); a sample only orders the merges, it decides none.
constexpr size_t kMaxRetrievalQueries = 256;
std::vector<size_t> retrieval_queries(size_t n, size_t max_queries = kMaxRetrievalQueries);

// "0.1.0" -> 0; "" or garbage -> -1.
int version_major(const std::string& version);

class PeerTable {
 public:
  PeerTable(std::string own_id, uint64_t own_instance, std::string own_version, std::string own_backend,
            PeerPolicy policy);

  // Each returns what changed (none = nothing worth logging): a state change is reported
  // once, not at every message.
  PeerEvent on_status(const transport::Status& s, double now);
  PeerEvent on_descriptors(const transport::DescriptorBatch& b, size_t wire_bytes, double now);
  // Peers silent for longer than the timeout become Lost.
  std::vector<PeerEvent> check_liveness(double now);

  // The peers a merge is due with now, most-waiting first; sets trigger/trigger_time. A
  // peer with a merged result is not due while one without is merging or due: its first T12
  // is worth more than a better one, and the merges share the robot's cores (in the
  // three-daemon swarm a remerge of the first peer ran beside the second's first merge).
  std::vector<std::string> due_merges(size_t own_keyframes, double now);

  // A merge attempt's life: queued (in_flight, set by the daemon), started by a worker,
  // then finished (a result, merged or no_overlap, recorded) or given up.
  void attempt_started(const std::string& robot_id, double now);
  void attempt_finished(const std::string& robot_id, size_t own_keyframes, size_t peer_keyframes, bool unanswered,
                        double now);
  // Which queued peer a free worker takes (queued: in queue order, as the daemon holds
  // them): one of `queued`, or empty when the table knows none of them. First merges
  // before remerges (as due_merges), and among first merges the smallest retrieval
  // distance first (the most likely overlap, which would otherwise wait behind merges that
  // find none); unscored ones after the scored, then queue order.
  std::string next_merge(const std::vector<std::string>& queued) const;
  // Should the running attempt with the peer end now (the merge's cancellation hook asks
  // this between steps)? Only a first merge (no merged result with the peer yet) is given
  // up, and only when all hold:
  //  - a fresher attempt is clearly likelier (give_up_distance_ratio and _margin) than
  //    the running one on the maps it started with: another active peer without a merged
  //    result waiting for a worker (queued), or the same peer scored against the grown
  //    own map (a merge of small maps that finds no overlap can hold a worker for
  //    seconds while the peers overlapping the newer own keyframes wait);
  //  - it ran for its budget (PeerPolicy::give_up_after_s, doubling a give-up in a row)
  //    and fewer than max_give_ups attempts in a row were given up.
  bool should_give_up(const std::string& robot_id, double now) const;
  // The attempt ended without a result: nothing is recorded, its trigger stands (the
  // latency counts from it) and it is due again at once, behind the peers waiting.
  void attempt_given_up(const std::string& robot_id, double now);

  PeerInfo* find(const std::string& robot_id);
  const PeerInfo* find(const std::string& robot_id) const;
  const std::map<std::string, PeerInfo>& peers() const { return peers_; }
  // The peer's descriptors in keyframe order (what merge_maps takes).
  std::vector<KeyframeDescriptor> descriptors_of(const std::string& robot_id) const;

  // Another process with our own id was seen (reported by on_status).
  bool own_id_collision() const { return own_collision_; }

 private:
  PeerInfo& entry(const std::string& robot_id);
  PeerEvent check_compatible(PeerInfo& p);

  std::string own_id_, own_version_, own_backend_;
  uint64_t own_instance_;
  PeerPolicy policy_;
  std::map<std::string, PeerInfo> peers_;
  // Instances seen per robot id, with when: an id whose instances alternate is two robots.
  std::map<std::string, std::map<uint64_t, double>> instances_;
  std::map<std::string, uint64_t> last_instance_;
  bool own_collision_ = false;
  std::map<uint64_t, bool> own_collision_reported_;
};

// ---- results ----------------------------------------------------------------------

// A result's score for "replace only by a better one": merged beats composed beats
// no_overlap; two merged results compare by core/verify's fit_score (the one rule used
// wherever a better fit is chosen).
double result_score(const transport::MergeResultMsg& r, double max_rmse_m);
bool better_result(const transport::MergeResultMsg& candidate, const transport::MergeResultMsg* current,
                   double max_rmse_m);

// Transforms between robots known from every merged result seen (own and others').
// compose() finds own <- target through intermediate robots when no direct result exists.
class ResultGraph {
 public:
  void add(const transport::MergeResultMsg& r);  // keeps the latest per (robot, peer)
  // Shortest chain own -> ... -> target over merged edges (either direction); nullopt when
  // none. `via` lists the intermediate robots, comma-separated. A chain of one edge is the
  // target's own result about `own`, inverted: via = the target. own's own results are
  // never returned (they are not compositions).
  std::optional<transport::MergeResultMsg> compose(const std::string& own, const std::string& target,
                                                    double now_stamp) const;
  // Every robot appearing in a result.
  std::vector<std::string> robots() const;
  const std::map<std::pair<std::string, std::string>, transport::MergeResultMsg>& edges() const { return edges_; }

 private:
  std::map<std::pair<std::string, std::string>, transport::MergeResultMsg> edges_;
};

// Pose <-> wire.
transport::Pose12 to_pose12(const Pose& T);
Pose from_pose12(const transport::Pose12& p);

}  // namespace frame::daemon
