#include "daemon/daemon.hpp"

#include "core/common/pose_check.hpp"
#include "core/index/index_refresh.hpp"
#include "core/index/place_index.hpp"
#include "core/io/sequence.hpp"
#include "core/scan/sensor.hpp"
#include "core/submap/voxel.hpp"
#include "daemon/decision_json.hpp"
#include "daemon/identity.hpp"
#include "daemon/silent_participants.hpp"
#include "daemon/message_json.hpp"
#include "daemon/sphere_server.hpp"
#include "daemon/state_store.hpp"
#include "daemon/submap_client.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/submap_codec.hpp"
#include "transport/validate.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <filesystem>
#include <mutex>
#include <random>
#include <set>
#include <shared_mutex>
#include <thread>
#include <variant>

namespace frame::daemon {

const char* to_string(MessageKind k) {
  switch (k) {
    case MessageKind::descriptors: return "descriptors";
    case MessageKind::status: return "status";
    case MessageKind::submap_request: return "submap_request";
    case MessageKind::submap_chunk: return "submap_chunk";
    case MessageKind::merge_result: return "merge_result";
    case MessageKind::keyframe: return "keyframe";
    case MessageKind::count: break;
  }
  return "unknown";
}

const char* to_string(DropReason r) {
  switch (r) {
    case DropReason::invalid: return "invalid";
    case DropReason::not_in_swarm: return "not_in_swarm";
    case DropReason::impostor: return "impostor";
    case DropReason::own_id: return "own_id";
    case DropReason::wrong_dims: return "wrong_dims";
    case DropReason::unknown_robot: return "unknown_robot";
    case DropReason::queue_full: return "queue_full";
    case DropReason::count: break;
  }
  return "unknown";
}

uint64_t DaemonStats::dropped_total() const {
  uint64_t n = 0;
  for (const auto& row : dropped)
    for (uint64_t c : row) n += c;
  return n;
}

namespace {

using Clock = std::chrono::steady_clock;

// The first drop of a (sender, kind, reason) is logged, then one in this many: a flood is
// visible in the log without drowning it.
constexpr uint64_t kDropLogEvery = 100;
// A participant silent this many peer timeouts after DDS reported it is warned about: a
// peer that stopped speaking counts as lost after one; three leave a loaded peer's slow
// handshake and start-up (seconds) far behind.
constexpr double kSilentPeerTimeouts = 3.0;
double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

uint64_t random_instance() {
  std::random_device rd;
  const uint64_t hi = rd(), lo = rd();
  const auto t = static_cast<uint64_t>(Clock::now().time_since_epoch().count());
  return ((hi << 32) | lo) ^ (t * 0x9E3779B97F4A7C15ull);
}

// A result as the wire carries it: every field of MergeResult by its IDL name, T_own_peer in
// the 4x4 transform shape (daemon/message_json.hpp); load_results() reads it back.
nlohmann::json result_json(const transport::MergeResultMsg& r) { return message_json(r); }

// Two transforms equal for republishing purposes (1 cm, 0.05 deg).
bool same_transform(const transport::Pose12& a, const transport::Pose12& b) {
  const Pose A = from_pose12(a), B = from_pose12(b);
  return translation_error(A, B) < 0.01 && rotation_error_deg(A, B) < 0.05;
}

PeerPolicy peer_policy(const DaemonParams& d) {
  PeerPolicy p;
  p.min_keyframes = d.min_keyframes;
  p.remerge_growth = d.remerge_growth;
  p.peer_timeout_s = d.peer_timeout_s;
  p.retry_unanswered_s = d.retry_unanswered_s;
  p.refresh_s = d.refresh_s;
  return p;
}

IdentityPolicy identity_policy(const DaemonConfig& c) {
  IdentityPolicy p;
  p.swarm = c.transport.swarm_robots;
  p.release_after_s = c.daemon.peer_timeout_s;
  return p;
}

SphereServerParams sphere_params(const DaemonConfig& c) {
  SphereServerParams p = reply_params(c.merge);
  p.max_radius_m = static_cast<float>(c.daemon.max_sphere_radius_m);
  p.map_voxel_m = c.daemon.map_voxel_m;
  p.thin_voxel_m = c.daemon.submap_voxel_m > 0 ? c.daemon.submap_voxel_m : c.merge.sphere.voxel_m;
  p.max_points = static_cast<size_t>(c.daemon.submap_max_points);
  p.queue.max_per_requester = static_cast<size_t>(c.daemon.sphere_queue_per_requester);
  return p;
}

struct QueuedKeyframe {
  Cloud scan;
  Pose T_map_sensor;
  double stamp = 0.0;
  std::optional<SensorInfo> sensor;
};

// A message that speaks as a robot, as heard (kept aside while its speaker's claim waits).
using Heard = std::variant<transport::Status, transport::DescriptorBatch, transport::MergeResultMsg>;
// Kept aside a (robot id, participant): a restart's statuses, its first descriptor batches
// (a 1000-keyframe map in batches of 10 is 100) and results, for the peer timeout.
constexpr size_t kHeldBackMessages = 256;
// ... and at most these bytes of it (a batch may hold up to 10k keyframes on the wire).
constexpr size_t kHeldBackBytes = 16u << 20;

size_t heard_bytes(const Heard& m) {
  if (const auto* b = std::get_if<transport::DescriptorBatch>(&m)) return transport::wire_bytes(*b);
  return 256;  // a Status or a MergeResult: a few hundred bytes
}
// Participants kept aside a robot id: a restart or two, and an impostor or two.
constexpr size_t kHeldBackParticipants = 4;

// results.json's "breakdown_ms" of a merge (read back by daemon/state_store.cpp).
nlohmann::json breakdown_json(const MergeBreakdown& b) {
  return {{"discovery", b.discovery_ms}, {"descriptors", b.descriptors_ms}, {"queue", b.queue_ms},
          {"spheres", b.spheres_ms}, {"compute", b.compute_ms}};
}

}  // namespace
struct Daemon::Impl {
  Impl(const DaemonConfig& c, uint64_t inst, std::unique_ptr<transport::Transport> t)
      : config(c),
        instance(inst),
        transport(std::move(t)),
        backend(make_descriptor_backend(c.merge.descriptor)),
        peers(c.robot_id, inst, FRAME_VERSION, backend->name(), peer_policy(c.daemon)),
        identity(c.robot_id, identity_policy(c)),
        silent(kSilentPeerTimeouts * c.daemon.peer_timeout_s),
        client(c.robot_id, [this](const transport::SubmapRequest& r) { transport->publish(r); }),
        start_time(Clock::now()),
        log(spdlog::default_logger()->clone(c.robot_id)),
        spheres(sphere_params(c), sphere_source(),
                [this](const transport::SubmapChunk& chunk) { transport->publish(chunk); }, log) {
    own.map = VoxelMap(c.daemon.map_voxel_m);
    // A reply is believed only from the participant that speaks for its responder.
    client.set_speaks_for([this](const std::string& robot, const transport::Origin& from) {
      std::lock_guard<std::mutex> lock(mutex);
      return identity.speaks_for(robot, from.participant);
    });
    restore_state();  // restart without loss
  }

  const DaemonConfig& config;
  const uint64_t instance;
  std::unique_ptr<transport::Transport> transport;
  std::unique_ptr<DescriptorBackend> backend;

  std::atomic<bool> running{false};
  std::atomic<uint64_t> keyframes_rejected{0};  // bad pose or points: logged and dropped
  std::thread ingest_thread, heartbeat_thread, persist_thread;
  std::vector<std::thread> merge_threads;

  // Ingest queue.
  mutable std::mutex ingest_mutex;
  mutable std::condition_variable ingest_cv;
  std::deque<QueuedKeyframe> ingest_queue;
  size_t ingest_busy = 0;

  // The own map: written by the ingest thread, read (shared) by merges and sphere replies.
  mutable std::shared_mutex map_mutex;
  RobotMap own;
  std::optional<SensorInfo> sensor;  // estimated from the first scan when not given

  // Peer bookkeeping: who is who, what they sent, what was decided. One mutex, held only
  // for bookkeeping (never across a merge, a sphere cut or a publish).
  mutable std::mutex mutex;
  std::condition_variable heartbeat_cv, merge_cv, persist_cv;
  // The heartbeat thread's tick (liveness, periods), and what wakes it before the tick: a
  // new own keyframe (a full batch to send, a merge due) or a peer's descriptors (a merge
  // due). Both waited for the tick, up to 50 ms each on the way from a keyframe to its merge.
  static constexpr std::chrono::milliseconds kHeartbeatTick{50};
  bool heartbeat_wanted = false;  // under `mutex`
  PeerTable peers;
  IdentityTable identity;
  // Participants DDS reported that never spoke (warned once). Its own mutex: every message
  // marks its participant heard, and the delivery thread must not wait on `mutex` for that.
  std::mutex silent_mutex;
  SilentParticipants silent;
  std::string keyframe_source;  // the participant feeding frame/keyframes (first one heard)
  ResultGraph graph;
  std::map<std::string, transport::MergeResultMsg> results;  // own current result per peer
  std::map<std::pair<std::string, std::string>, transport::MergeResultMsg> swarm;  // seen on the bus
  // What participants that do not hold the id they speak as said (hear_locked), by id and
  // participant: bounded, and used only if that participant takes the id over.
  struct HeldBack {
    std::deque<Heard> messages;
    size_t bytes = 0;
  };
  std::map<std::string, std::map<std::string, HeldBack>> held_back;
  // Results about robots not heard of yet (transient-local replay may bring them first).
  std::map<std::pair<std::string, std::string>, transport::MergeResultMsg> unconfirmed;
  std::vector<MergeRecord> records;
  std::deque<std::string> merge_queue;
  std::vector<KeyframeDescriptor> batch;  // own keyframes not broadcast yet
  uint32_t next_batch = 0;
  DaemonStats stats;
  bool state_dirty = true;
  std::function<void(const MergeRecord&)> on_merge;


  SubmapClient client;
  Clock::time_point start_time;
  std::shared_ptr<spdlog::logger> log;
  SphereServer spheres;  // after log and the map: it uses both

  double now() const { return std::chrono::duration<double>(Clock::now() - start_time).count(); }

  // ---- dropping: counted, logged sparingly ---------------------------------------------

  void drop_locked(MessageKind kind, DropReason why, const transport::Origin& from, const std::string& speaks_as,
                   const std::string& detail = "") {
    uint64_t& n = stats.dropped[static_cast<size_t>(kind)][static_cast<size_t>(why)];
    ++n;
    if (n == 1 || n % kDropLogEvery == 0)
      log->warn("dropped {} from participant {} speaking as \"{}\": {}{}{} ({} so far)", to_string(kind),
                from.participant, speaks_as, to_string(why), detail.empty() ? "" : ": ", detail, n);
  }

  void drop(MessageKind kind, DropReason why, const transport::Origin& from, const std::string& speaks_as,
            const std::string& detail = "") {
    std::lock_guard<std::mutex> lock(mutex);
    drop_locked(kind, why, from, speaks_as, detail);
  }

  // A message that speaks as a robot: its speaker is checked (daemon/identity.hpp), then it
  // is used. One from a participant that does not hold the id is an impostor's, or a
  // restarted robot's whose old participant DDS has not reported gone yet: it is counted
  // and kept aside (bounded), and used if that participant takes the id over, so that a
  // restart loses none of the descriptors it sent meanwhile (transient-local history is
  // delivered once).
  void hear_locked(MessageKind kind, const std::string& robot_id, const transport::Origin& from, Heard msg) {
    const Claim c = identity.claim(robot_id, from.participant, now());
    switch (c) {
      case Claim::accepted: break;
      case Claim::own_id: return drop_locked(kind, DropReason::own_id, from, robot_id);
      case Claim::not_in_swarm: return drop_locked(kind, DropReason::not_in_swarm, from, robot_id);
      case Claim::impostor: {
        drop_locked(kind, DropReason::impostor, from, robot_id, "held by participant " + identity.holder(robot_id));
        auto& challengers = held_back[robot_id];
        if (!challengers.count(from.participant) && challengers.size() >= kHeldBackParticipants) return;
        auto& q = challengers[from.participant];
        const size_t bytes = heard_bytes(msg);
        if (bytes > kHeldBackBytes) return;
        q.bytes += bytes;
        q.messages.push_back(std::move(msg));
        while (q.messages.size() > kHeldBackMessages || q.bytes > kHeldBackBytes) {
          q.bytes -= heard_bytes(q.messages.front());
          q.messages.pop_front();
        }
        return;
      }
    }
    auto it = held_back.find(robot_id);
    if (it != held_back.end()) {
      // This participant holds the id now: what it said while it did not is heard first,
      // statuses before the rest (a new instance's status resets what is kept of the old).
      std::deque<Heard> earlier;
      if (auto q = it->second.find(from.participant); q != it->second.end()) earlier = std::move(q->second.messages);
      held_back.erase(it);
      for (auto& m : earlier)
        if (std::holds_alternative<transport::Status>(m)) use_locked(m, from);
      if (std::holds_alternative<transport::Status>(msg)) use_locked(msg, from);
      for (auto& m : earlier)
        if (!std::holds_alternative<transport::Status>(m)) use_locked(m, from);
      if (!std::holds_alternative<transport::Status>(msg)) use_locked(msg, from);
      return;
    }
    use_locked(msg, from);
  }

  void use_locked(const Heard& msg, const transport::Origin& from) {
    if (const auto* s = std::get_if<transport::Status>(&msg)) {
      log_event(peers.on_status(*s, now()));
      promote_unconfirmed_locked();
    } else if (const auto* b = std::get_if<transport::DescriptorBatch>(&msg)) {
      use_descriptors_locked(*b, from);
    } else if (const auto* r = std::get_if<transport::MergeResultMsg>(&msg)) {
      use_result_locked(*r, from);
    }
  }

  void use_descriptors_locked(const transport::DescriptorBatch& b, const transport::Origin& from) {
    // Same backend, other sizes: not comparable, and merge_maps would fail on them. An
    // other backend is reported incompatible by the peer table.
    if (b.backend == backend->name())
      for (const auto& k : b.keyframes)
        if (k.q_codes.size() != static_cast<size_t>(backend->q_size()))
          return drop_locked(MessageKind::descriptors, DropReason::wrong_dims, from, b.robot_id,
                             "keyframe " + std::to_string(k.keyframe) + " has q " + std::to_string(k.q_codes.size()) +
                                 ", expected " + std::to_string(backend->q_size()));
    log_event(peers.on_descriptors(b, transport::wire_bytes(b), now()));
    promote_unconfirmed_locked();
  }

  void use_result_locked(const transport::MergeResultMsg& r, const transport::Origin& from) {
    if (r.peer_id == r.robot_id || !identity.in_swarm(r.peer_id))
      return drop_locked(MessageKind::merge_result, DropReason::not_in_swarm, from, r.robot_id,
                         "about \"" + r.peer_id + "\"");
    if (!known_robot_locked(r.peer_id)) {
      const bool first = unconfirmed.count({r.robot_id, r.peer_id}) == 0;
      unconfirmed[{r.robot_id, r.peer_id}] = r;
      if (first)
        drop_locked(MessageKind::merge_result, DropReason::unknown_robot, from, r.robot_id,
                    "about \"" + r.peer_id + "\", kept aside until it is heard");
      return;
    }
    swarm[{r.robot_id, r.peer_id}] = r;
    graph.add(r);
  }

  // Results kept aside until the robots they name are heard of.
  void promote_unconfirmed_locked() {
    for (auto it = unconfirmed.begin(); it != unconfirmed.end();) {
      const auto& r = it->second;
      if (known_robot_locked(r.peer_id)) {
        swarm[it->first] = r;
        graph.add(r);
        it = unconfirmed.erase(it);
      } else {
        ++it;
      }
    }
  }

  bool known_robot_locked(const std::string& id) const {
    if (!identity.in_swarm(id) && id != config.robot_id) return false;
    return id == config.robot_id || peers.find(id) != nullptr;
  }

  void log_event(const PeerEvent& e) const {
    if (!e) return;
    if (e.is_error()) log->error("{}", e.text);
    else if (e.is_warning()) log->warn("{}", e.text);
    else log->info("{}", e.text);
  }

  // ---- transport callbacks: validate, check the speaker, store and queue ----------------

  transport::Handlers handlers() {
    transport::Handlers h;
    h.on_status = [this](const transport::Status& s, const transport::Origin& from) {
      if (const auto bad = transport::validate(s))
        return drop(MessageKind::status, DropReason::invalid, from, s.robot_id, transport::describe(*bad));
      std::lock_guard<std::mutex> lock(mutex);
      if (s.robot_id == config.robot_id) {
        // Another process with our id: reported once (a misconfigured robot), never used.
        if (s.instance != instance) drop_locked(MessageKind::status, DropReason::own_id, from, s.robot_id);
        log_event(peers.on_status(s, now()));
        return;
      }
      hear_locked(MessageKind::status, s.robot_id, from, Heard{s});
    };
    h.on_descriptors = [this](const transport::DescriptorBatch& b, const transport::Origin& from) {
      if (const auto bad = transport::validate(b))
        return drop(MessageKind::descriptors, DropReason::invalid, from, b.robot_id, transport::describe(*bad));
      std::lock_guard<std::mutex> lock(mutex);
      if (b.robot_id == config.robot_id) return;  // another process with our id: reported by on_status
      hear_locked(MessageKind::descriptors, b.robot_id, from, Heard{b});
      heartbeat_wanted = true;  // a merge may be due now
      heartbeat_cv.notify_one();
    };
    h.on_submap_request = [this](const transport::SubmapRequest& r, const transport::Origin& from) {
      if (r.responder != config.robot_id) return;
      if (const auto bad = transport::validate(r))
        return drop(MessageKind::submap_request, DropReason::invalid, from, r.requester, transport::describe(*bad));
      {
        std::lock_guard<std::mutex> lock(mutex);
        // A requester need not be a robot (frame export), but one that uses a robot's id
        // must be that robot, and with an allow-list only the swarm is served.
        if (!identity.in_swarm(r.requester))
          return drop_locked(MessageKind::submap_request, DropReason::not_in_swarm, from, r.requester);
        const std::string holder = identity.holder(r.requester);
        if (r.requester == config.robot_id || (!holder.empty() && holder != from.participant))
          return drop_locked(MessageKind::submap_request, DropReason::impostor, from, r.requester);
      }
      if (spheres.submit(r) == Enqueue::refused)
        drop(MessageKind::submap_request, DropReason::queue_full, from, r.requester);
    };
    h.on_submap_chunk = [this](const transport::SubmapChunk& c, const transport::Origin& from) {
      if (c.requester != config.robot_id) return;
      if (const auto bad = transport::validate(c))
        return drop(MessageKind::submap_chunk, DropReason::invalid, from, c.responder, transport::describe(*bad));
      client.on_chunk(c, from);
    };
    h.on_merge_result = [this](const transport::MergeResultMsg& r, const transport::Origin& from) {
      if (const auto bad = transport::validate(r))
        return drop(MessageKind::merge_result, DropReason::invalid, from, r.robot_id, transport::describe(*bad));
      std::lock_guard<std::mutex> lock(mutex);
      // Only the robot a result names speaks for it: robot_id is its author.
      hear_locked(MessageKind::merge_result, r.robot_id, from, Heard{r});
    };
    h.on_keyframe = [this](const transport::KeyframeMsg& k, const transport::Origin& from) {
      if (k.robot_id != config.robot_id) return;
      if (const auto bad = transport::validate(k)) {
        ++keyframes_rejected;
        return drop(MessageKind::keyframe, DropReason::invalid, from, k.robot_id, transport::describe(*bad));
      }
      {
        // The own map has one author: the first participant that feeds it.
        std::lock_guard<std::mutex> lock(mutex);
        if (keyframe_source.empty()) keyframe_source = from.participant;
        if (keyframe_source != from.participant) {
          ++keyframes_rejected;
          return drop_locked(MessageKind::keyframe, DropReason::impostor, from, k.robot_id,
                             "keyframes come from participant " + keyframe_source);
        }
      }
      Cloud scan;
      scan.reserve(k.xyz.size() / 3);
      for (size_t i = 0; i + 2 < k.xyz.size(); i += 3) scan.emplace_back(k.xyz[i], k.xyz[i + 1], k.xyz[i + 2]);
      enqueue_keyframe({std::move(scan), from_pose12(k.pose), k.stamp, std::nullopt});
    };
    h.on_participant = [this](const std::string& who, bool alive) {
      log->debug("participant {} {}", who, alive ? "appeared" : "left");
      {
        std::lock_guard<std::mutex> lock(silent_mutex);
        if (alive) return silent.appeared(who, now());
        silent.left(who);
      }
      std::lock_guard<std::mutex> lock(mutex);
      identity.participant_left(who);
      if (keyframe_source == who) keyframe_source.clear();
    };
    // Whatever a message becomes, its participant spoke (SilentParticipants).
#define FRAME_NOTE_HEARD(Msg, Idl, topic, handler, ...)                                           \
  h.handler = [this, inner = std::move(h.handler)](const transport::Msg& m, const transport::Origin& from) { \
    {                                                                                              \
      std::lock_guard<std::mutex> lock(silent_mutex);                                              \
      silent.heard(from.participant);                                                              \
    }                                                                                              \
    if (inner) inner(m, from);                                                                     \
  };
    FRAME_WIRE_MESSAGES(FRAME_NOTE_HEARD)
#undef FRAME_NOTE_HEARD
    return h;
  }

  void enqueue_keyframe(QueuedKeyframe k) {
    std::lock_guard<std::mutex> lock(ingest_mutex);
    ingest_queue.push_back(std::move(k));
    ingest_cv.notify_one();
  }

  // ---- ingest thread ----------------------------------------------------------------

  void ingest_loop() {
    while (true) {
      QueuedKeyframe k;
      {
        std::unique_lock<std::mutex> lock(ingest_mutex);
        ingest_cv.wait(lock, [&] { return !running || !ingest_queue.empty(); });
        if (!running) return;
        k = std::move(ingest_queue.front());
        ingest_queue.pop_front();
        ++ingest_busy;
      }
      try {
        ingest(k);
      } catch (const std::exception& e) {
        log->error("keyframe dropped: {}", e.what());
      }
      std::lock_guard<std::mutex> lock(ingest_mutex);
      --ingest_busy;
      ingest_cv.notify_all();
    }
  }

  void ingest(QueuedKeyframe& k) {
    if (const auto why = pose_problem(k.T_map_sensor)) {
      ++keyframes_rejected;
      throw std::invalid_argument(describe(*why));
    }
    const size_t before = k.scan.size();
    k.scan.erase(std::remove_if(k.scan.begin(), k.scan.end(), [](const Eigen::Vector3f& p) { return !p.allFinite(); }),
                 k.scan.end());
    if (k.scan.size() < before) log->warn("keyframe: {} non-finite points dropped", before - k.scan.size());
    if (k.sensor) sensor = k.sensor;
    if (!sensor) {
      sensor = estimate_sensor(k.scan);
      log->info("sensor estimated from the first scan: {} beams, {:.1f}..{:.1f} deg", sensor->beams,
                sensor->vfov_min_deg, sensor->vfov_max_deg);
    }
    KeyframeDescriptor kd;
    kd.T_map_sensor = k.T_map_sensor;
    kd.d = backend->compute(k.scan, k.T_map_sensor, *sensor);
    size_t n_keyframes = 0, n_points = 0;
    {
      std::unique_lock<std::shared_mutex> lock(map_mutex);
      kd.keyframe = static_cast<int>(own.keyframes.size());
      own.map.insert(k.scan, k.T_map_sensor);
      own.keyframes.push_back(kd);
      snapshot_sensor = sensor;  // restart without loss: the sensor the snapshot's descriptors used
      n_keyframes = own.keyframes.size();
      n_points = own.map.size();
    }
    std::lock_guard<std::mutex> lock(mutex);
    batch.push_back(std::move(kd));
    stats.keyframes = n_keyframes;
    stats.map_points = n_points;
    state_dirty = true;
    heartbeat_wanted = true;  // a full batch, or a merge this keyframe makes due, goes now, not at the next tick
    heartbeat_cv.notify_one();
  }

  // ---- heartbeat thread: status, batches, liveness, triggers, composition -------------

  void heartbeat_loop() {
    double last_status = -1e9, last_flush = now();
    while (running) {
      {
        std::unique_lock<std::mutex> lock(mutex);
        heartbeat_cv.wait_for(lock, kHeartbeatTick, [&] { return !running.load() || heartbeat_wanted; });
        heartbeat_wanted = false;
        if (!running) break;
      }
      try {
        const double t = now();
        if (t - last_status >= config.daemon.status_period_s) {
          publish_status();
          last_status = t;
        }
        flush_batch(t, last_flush);
        housekeeping(t);
      } catch (const std::exception& e) {
        log->error("heartbeat: {}", e.what());
      }
    }
  }

  void publish_status() {
    transport::Status s;
    s.robot_id = config.robot_id;
    s.version = FRAME_VERSION;
    s.descriptor_backend = backend->name();
    s.instance = instance;
    s.stamp = wall_seconds();
    {
      std::shared_lock<std::shared_mutex> lock(map_mutex);
      s.keyframes = static_cast<uint32_t>(own.keyframes.size());
      s.map_points = own.map.size();
    }
    transport->publish(s);
  }

  void flush_batch(double t, double& last_flush) {
    if (hold_restored && !release_restored(t)) return;  // restart without loss
    std::vector<KeyframeDescriptor> due;
    {
      std::lock_guard<std::mutex> lock(mutex);
      const bool full = batch.size() >= static_cast<size_t>(config.daemon.batch_size);
      const bool old = !batch.empty() && t - last_flush >= config.daemon.batch_period_s;
      if (!full && !old) {
        if (batch.empty()) last_flush = t;
        return;
      }
      const size_t n = std::min(batch.size(), static_cast<size_t>(config.daemon.batch_size));
      due.assign(std::make_move_iterator(batch.begin()), std::make_move_iterator(batch.begin() + n));
      batch.erase(batch.begin(), batch.begin() + n);
    }
    transport::DescriptorBatch b = transport::encode_descriptor_batch(due);
    b.robot_id = config.robot_id;
    b.backend = backend->name();
    {
      std::lock_guard<std::mutex> lock(mutex);
      b.batch = next_batch++;
      stats.descriptor_bytes_sent += transport::wire_bytes(b);
    }
    last_flush = t;
    transport->publish(b);
  }

  // The retrieval distance of every peer without a merged result (PeerInfo::retrieval_distance)
  // against the own map, so that the workers take the likeliest overlap first. The own
  // index is kept between heartbeats: new peer descriptors are scored against it at once,
  // and it is rebuilt over a grown own map as IndexRefresh allows (every 0.2 s while a
  // build is cheap, at most 2 % of a core at any map size).
  std::optional<PlaceIndex> rescore_index;
  IndexRefresh rescore_refresh;
  std::map<std::string, size_t> rescored_peer_kf;

  static bool awaits_first_merge(const PeerInfo& p) {
    return p.state == PeerState::Active && !p.has_merged && !p.descriptors.empty();
  }

  void rescore(double t, size_t own_kf) {
    // The peers' q are copied (a bounded sample, retrieval_queries) and queried outside
    // the mutex, which the transport callbacks and the workers take. A peer is scored again
    // when its descriptors or the own index changed.
    const bool rebuild = rescore_refresh.due(t, own_kf);
    std::map<std::string, std::vector<std::vector<float>>> queries;
    {
      std::lock_guard<std::mutex> lock(mutex);
      for (const auto& [id, p] : peers.peers()) {
        if (!awaits_first_merge(p)) continue;
        auto it = rescored_peer_kf.find(id);
        if (!rebuild && rescore_index && it != rescored_peer_kf.end() && it->second == p.descriptors.size()) continue;
        std::vector<const std::vector<float>*> qs;
        for (const auto& [k, d] : p.descriptors) qs.push_back(&d.d.q);
        auto& out = queries[id];
        for (size_t i : retrieval_queries(qs.size())) out.push_back(*qs[i]);
        rescored_peer_kf[id] = p.descriptors.size();
      }
    }
    if (queries.empty()) return;  // nothing to score: the index waits until a peer needs it
    if (rebuild || !rescore_index) {
      std::shared_lock<std::shared_mutex> lock(map_mutex);
      if (own.keyframes.empty()) return;
      const auto t0 = std::chrono::steady_clock::now();
      rescore_index.emplace(own.keyframes);
      rescore_refresh.built(t, own.keyframes.size(),
                            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    std::map<std::string, float> best;
    for (const auto& [id, qs] : queries) {
      float d = -1.0f;
      for (const auto& q : qs) {
        if (static_cast<int>(q.size()) != rescore_index->dim()) continue;
        const auto nn = rescore_index->knn(q, 1);
        if (!nn.empty() && (d < 0 || nn.front().distance < d)) d = nn.front().distance;
      }
      best[id] = d;
    }
    std::lock_guard<std::mutex> lock(mutex);
    for (const auto& [id, d] : best)
      if (PeerInfo* p = peers.find(id)) p->retrieval_distance = d;
  }

  // Liveness, merge triggers, composition.
  void housekeeping(double t) {
    size_t own_kf = 0;
    {
      std::shared_lock<std::shared_mutex> lock(map_mutex);
      own_kf = own.keyframes.size();
    }
    rescore(t, own_kf);
    std::vector<transport::MergeResultMsg> to_publish;
    {
      std::lock_guard<std::mutex> lock(mutex);
      for (const auto& e : peers.check_liveness(t)) log_event(e);
      std::vector<SilentParticipant> silent_now;
      {
        std::lock_guard<std::mutex> silent_lock(silent_mutex);
        silent_now = silent.due(t);
      }
      for (const auto& p : silent_now) {
        ++stats.silent_participants;
        log->warn("participant {} appeared {:.0f} s ago and has sent nothing FRAME reads: a reader-only tool, "
                  "another program on this domain, or a peer whose DDS Security handshake never completed "
                  "(Cyclone 0.10 with Fast DDS 2.9.1 can deadlock there, README \"Securing a swarm\"; restarting "
                  "either daemon runs it again)",
                  p.participant, p.silent_s);
      }
      for (const auto& id : peers.due_merges(own_kf, t)) {
        PeerInfo* p = peers.find(id);
        p->in_flight = true;
        merge_queue.push_back(id);
        log->info("merge with {} queued ({}: own {} keyframes, peer {}, retrieval distance {:.3f})", id, p->trigger,
                  own_kf, p->descriptors.size(), p->retrieval_distance);
        merge_cv.notify_one();
      }
      if (config.daemon.compose) to_publish = compose_locked();
    }
    for (const auto& r : to_publish) transport->publish(r);
  }

  // Results through a third robot for the peers without a direct merge.
  std::vector<transport::MergeResultMsg> compose_locked() {
    std::vector<transport::MergeResultMsg> out;
    std::set<std::string> targets;
    for (const auto& [id, p] : peers.peers())
      if (p.state == PeerState::Active || p.state == PeerState::Lost) targets.insert(id);
    for (const auto& id : graph.robots())
      if (id != config.robot_id && known_robot_locked(id)) targets.insert(id);
    for (const auto& id : targets) {
      auto cur = results.find(id);
      if (cur != results.end() && cur->second.status == "merged") continue;
      auto c = graph.compose(config.robot_id, id, wall_seconds());
      if (!c) continue;
      if (cur != results.end() && cur->second.status == "composed" && cur->second.via == c->via &&
          same_transform(cur->second.T_own_peer, c->T_own_peer))
        continue;
      log->info("composed {} <- {} via {}", config.robot_id, id, c->via);
      results[id] = *c;
      ++stats.results_published;
      state_dirty = true;
      persist_cv.notify_one();
      out.push_back(*c);
    }
    return out;
  }

  // ---- serving spheres (daemon/sphere_server.hpp) -------------------------------------

  SphereSource sphere_source() {
    SphereSource src;
    src.keyframes = [this] {
      std::shared_lock<std::shared_mutex> lock(map_mutex);
      return own.keyframes.size();
    };
    src.cut = [this](int keyframe, float radius) -> std::optional<std::pair<Eigen::Vector3d, Cloud>> {
      std::shared_lock<std::shared_mutex> lock(map_mutex);
      if (keyframe < 0 || static_cast<size_t>(keyframe) >= own.keyframes.size()) return std::nullopt;
      const Eigen::Vector3d center = own.keyframes[keyframe].T_map_sensor.translation();
      return std::make_pair(center, own.map.sphere(center, radius));
    };
    src.w = [this](int keyframe) -> std::vector<float> {
      std::shared_lock<std::shared_mutex> lock(map_mutex);
      if (keyframe < 0 || static_cast<size_t>(keyframe) >= own.keyframes.size()) return {};
      return own.keyframes[keyframe].d.w;
    };
    return src;
  }

  // ---- merge workers ----------------------------------------------------------------

  void merge_loop() {
    while (true) {
      std::string peer;
      {
        std::unique_lock<std::mutex> lock(mutex);
        merge_cv.wait(lock, [&] { return !running || !merge_queue.empty(); });
        if (!running) return;
        // next_merge names one of the queued ids, or none when the table knows none of them.
        peer = peers.next_merge({merge_queue.begin(), merge_queue.end()});
        if (peer.empty()) {
          merge_queue.clear();
          continue;
        }
        merge_queue.erase(std::find(merge_queue.begin(), merge_queue.end(), peer));
      }
      try {
        run_merge(peer);
      } catch (const std::exception& e) {
        log->error("merge with {} failed: {}", peer, e.what());
        // Counted as an attempt, so that it is tried again on growth or refresh, not in a loop.
        const size_t own_kf = own_keyframes_now();
        std::lock_guard<std::mutex> lock(mutex);
        ++stats.merge_faults;
        if (const PeerInfo* p = peers.find(peer)) peers.attempt_finished(peer, own_kf, p->descriptors.size(), false, now());
      }
    }
  }

  size_t own_keyframes_now() const {
    std::shared_lock<std::shared_mutex> lock(map_mutex);
    return own.keyframes.size();
  }

  void run_merge(const std::string& peer_id) {
    MergeRecord rec;
    RobotMap snapshot;
    {
      // A copy: keyframes keep arriving while the merge runs.
      std::shared_lock<std::shared_mutex> lock(map_mutex);
      snapshot = own;
    }
    std::vector<KeyframeDescriptor> peer_desc;
    double trigger_time = now(), first_seen = 0.0;
    {
      std::lock_guard<std::mutex> lock(mutex);
      const PeerInfo* p = peers.find(peer_id);
      if (!p) return;
      peer_desc = peers.descriptors_of(peer_id);
      trigger_time = p->trigger_time >= 0 ? p->trigger_time : now();
      first_seen = p->first_seen >= 0 ? std::min(p->first_seen, trigger_time) : trigger_time;
      rec.trigger = p->trigger;
      rec.descriptor_bytes = p->descriptor_bytes;
      rec.peer_map_points = p->map_points;
      peers.attempt_started(peer_id, now());
    }
    rec.own_keyframes = snapshot.keyframes.size();
    rec.peer_keyframes = peer_desc.size();
    rec.own_map_points = snapshot.map.size();

    // A peer that answered nothing to one request (with its retries) is not asked again in
    // this merge: a silent peer costs one request's timeout, not one per candidate.
    bool peer_silent = false;
    // The peer's w of each keyframe whose sphere came (transport/descriptor_wire.hpp).
    std::map<int, std::vector<float>> peer_w;
    const SphereRequest sphere = [&](int keyframe, double r) -> std::optional<Cloud> {
      if (!running || peer_silent) return std::nullopt;
      SubmapRequestStats st;
      PackedW w;
      const auto t_sphere = Clock::now();
      auto pts = client.request(peer_id, keyframe, r, config.daemon.submap_timeout_s, config.daemon.submap_retries, &st, &w);
      if (pts && !w.codes.empty()) {
        UnpackedVector u = unpack_w(w, static_cast<size_t>(backend->w_size()));
        if (u.error) log->warn("peer {} sent keyframe {}'s w with {} {} (expected {} values): not used", peer_id, keyframe,
                               to_string(u.error->check), u.error->value, backend->w_size());
        else peer_w[keyframe] = std::move(u.values);
      }
      rec.breakdown.spheres_ms += std::chrono::duration<double, std::milli>(Clock::now() - t_sphere).count();
      ++rec.sphere_requests;
      rec.sphere_answered += st.answered ? 1 : 0;
      rec.submap_bytes += st.wire_bytes;
      if (!st.answered && st.wire_bytes == 0) peer_silent = true;
      return pts;
    };
    const auto t0 = Clock::now();
    rec.breakdown.discovery_ms = first_seen * 1000.0;
    rec.breakdown.descriptors_ms = (trigger_time - first_seen) * 1000.0;
    rec.breakdown.queue_ms = std::max(0.0, now() - trigger_time) * 1000.0;
    const PeerWRequest w_of = [&](int keyframe) -> std::optional<std::vector<float>> {
      const auto it = peer_w.find(keyframe);
      if (it == peer_w.end()) return std::nullopt;
      return it->second;
    };
    // A stop ends the merge at its next step (merge_maps checks between candidates,
    // confirmations and before the refinement): within the stop's grace even on a loaded CPU.
    // So does a first merge that holds a worker others wait for with maps grown since
    // (PeerTable::should_give_up): it is due again at once, with the fresher maps.
    const MergeCancelled cancelled = [&] {
      if (!running.load()) return true;
      std::lock_guard<std::mutex> lock(mutex);
      return peers.should_give_up(peer_id, now());
    };
    const MergeOutcome out = merge_maps(snapshot, peer_desc, sphere, *backend, config.merge, w_of, cancelled);
    rec.merge_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (out.status == MergeStatus::Cancelled) {
      // Not a result: nothing published, recorded or counted as an attempt.
      if (!running) {
        log->info("merge with {} cancelled after {:.0f} ms ({} fits): stopping", peer_id, rec.merge_ms,
                  out.hypotheses.size());
        return;
      }
      {
        std::lock_guard<std::mutex> lock(mutex);
        peers.attempt_given_up(peer_id, now());
        ++stats.merges_given_up;
        heartbeat_wanted = true;  // queued again at the next tick, not at the next period
      }
      heartbeat_cv.notify_one();
      log->info("merge with {} given up after {:.0f} ms ({} fits, own {} / peer {} keyframes): a likelier attempt "
                "waits (another peer's, or this one's on the grown maps); due again",
                peer_id, rec.merge_ms, out.hypotheses.size(), rec.own_keyframes, rec.peer_keyframes);
      return;
    }
    rec.breakdown.compute_ms = std::max(0.0, rec.merge_ms - rec.breakdown.spheres_ms);
    rec.reason = describe(out.decision);
    rec.decision = out.decision;

    transport::MergeResultMsg& m = rec.result;
    m.robot_id = config.robot_id;
    m.peer_id = peer_id;
    m.status = to_string(out.status);
    m.T_own_peer = to_pose12(out.T_own_peer);
    m.own_keyframe = out.match.own_keyframe;
    m.peer_keyframe = out.match.peer_keyframe;
    m.fitness = out.quality.fitness;
    m.rmse_m = out.quality.rmse_m;
    m.inlier_ratio = out.quality.common_inlier_ratio;
    m.min_eigenvalue = out.quality.min_eigenvalue;
    m.stamp = wall_seconds();

    if (!running) return;  // stopping: do not publish a merge cut short
    {
      std::lock_guard<std::mutex> lock(mutex);
      PeerInfo* p = peers.find(peer_id);
      const bool unanswered = rec.sphere_requests > 0 && rec.sphere_answered == 0;
      if (p) peers.attempt_finished(peer_id, rec.own_keyframes, rec.peer_keyframes, unanswered, now());
      auto cur = results.find(peer_id);
      rec.published = better_result(m, cur == results.end() ? nullptr : &cur->second, config.merge.verify.max_rmse_m);
      if (p && m.status == "merged") p->has_merged = true;
      if (rec.published) {
        results[peer_id] = m;
        if (m.status == "merged") graph.add(m);
        ++stats.results_published;
      }
      ++stats.merges;
      stats.submap_bytes_received += rec.submap_bytes;
      rec.latency_ms = (now() - trigger_time) * 1000.0;
      records.push_back(rec);
      state_dirty = true;
      persist_cv.notify_one();
      if (unanswered)
        log->warn("peer {} did not answer any of {} sphere requests; retrying in {:.0f} s", peer_id,
                  rec.sphere_requests, config.daemon.retry_unanswered_s);
    }
    if (rec.published) transport->publish(m);
    log_merge(rec);
    if (on_merge) on_merge(rec);
  }

  void log_merge(const MergeRecord& r) {
    const auto& m = r.result;
    if (m.status == "merged") {
      const Pose T = from_pose12(m.T_own_peer);
      const Eigen::Vector3d t = T.translation();
      const double yaw = std::atan2(T.linear()(1, 0), T.linear()(0, 0)) * 180.0 / M_PI;
      log->info("T12 {} <- {}: t=({:.2f}, {:.2f}, {:.2f}) yaw {:.1f} deg, rmse {:.3f} m, inliers {:.2f}, "
                "keyframes {}/{}, {} ms ({} trigger; queue {} + spheres {} + compute {} ms, after discovery {} + "
                "descriptors {} ms), {} KiB{}",
                m.robot_id, m.peer_id, t.x(), t.y(), t.z(), yaw, m.rmse_m, m.inlier_ratio, m.own_keyframe,
                m.peer_keyframe, static_cast<int>(r.latency_ms), r.trigger, static_cast<int>(r.breakdown.queue_ms),
                static_cast<int>(r.breakdown.spheres_ms), static_cast<int>(r.breakdown.compute_ms),
                static_cast<int>(r.breakdown.discovery_ms), static_cast<int>(r.breakdown.descriptors_ms),
                (r.descriptor_bytes + r.submap_bytes) / 1024, r.published ? "" : " (kept the better one)");
    } else {
      log->info("no overlap with {} yet ({} own / {} peer keyframes, {} sphere requests): {}", m.peer_id,
                r.own_keyframes, r.peer_keyframes, r.sphere_requests, r.reason);
    }
  }

  // ---- restart without loss (daemon/state_store.hpp) --------------------------------
  // At construction the snapshot (own keyframes and map) and results.json are read back; the
  // restored descriptors and results are published again, since peers may have restarted
  // too. persist() saves the snapshot when the keyframes changed since the last save.

  std::optional<SensorInfo> snapshot_sensor;  // written under map_mutex by the ingest thread
  size_t snapshot_keyframes = 0;              // keyframes in keyframes.bin (as loaded or last saved)
  bool snapshot_saved = false;                // keyframes.bin matches snapshot_keyframes
  // A peer that knew our previous instance resets what it holds of us when our new Status
  // reaches it: descriptors arriving before that would be thrown away. So the restored
  // batches and results wait until a peer has been heard for two heartbeats (by then our
  // Status has reached it), or the peer timeout passed with nobody heard (late joiners get
  // them from the transient-local history).
  bool hold_restored = false;
  double restored_peer_heard_at = -1.0;
  std::vector<transport::MergeResultMsg> restored_results;

  void restore_state() {
    if (config.state_dir.empty()) return;
    std::error_code ec;
    if (!std::filesystem::is_directory(config.state_dir, ec)) return;
    const auto t0 = Clock::now();
    if (const size_t n = remove_stale_temporaries(config.state_dir))
      log->warn("state: removed {} temporary file(s) a killed write left in {}", n, config.state_dir);
    const auto report = [&](const LoadReport& r, const char* what) {
      if (r.status == LoadStatus::moved_aside) {
        ++stats.state_files_moved_aside;
        log->error("state: {} is {} ({}): moved aside to {}; starting without its {}", r.file, to_string(r.problem),
                   r.detail, r.moved_to.empty() ? "(nowhere, ignored)" : r.moved_to, what);
      }
      for (const auto& d : r.dropped) log->warn("state: {}: dropped {}", r.file, d);
    };
    Snapshot snap;
    const LoadReport rs = load_snapshot(config.state_dir, config.robot_id,
                                        descriptor_identity(backend->name(), config.merge.descriptor),
                                        config.daemon.map_voxel_m, &snap);
    report(rs, "keyframes and map");
    if (rs.status == LoadStatus::loaded) {
      own.keyframes = std::move(snap.keyframes);
      own.map.insert(snap.map_points);
      if (snap.sensor) sensor = snapshot_sensor = snap.sensor;
      batch = own.keyframes;
      snapshot_keyframes = own.keyframes.size();
      snapshot_saved = true;
      stats.keyframes = stats.restored_keyframes = own.keyframes.size();
      stats.map_points = stats.restored_map_points = own.map.size();
    }
    std::vector<transport::MergeResultMsg> loaded;
    const LoadReport rr = load_results(config.state_dir, config.robot_id, &loaded, &records);
    report(rr, "results");
    for (const auto& m : loaded) {
      results[m.peer_id] = m;
      if (m.status == "merged") graph.add(m);
    }
    restored_results = loaded;
    stats.restored_results = loaded.size();
    stats.restored_merges = records.size();
    stats.merges = records.size();
    hold_restored = !own.keyframes.empty() || !restored_results.empty();
    log->info("state: restored {} keyframes, {} map points, {} results, {} merge records from {} in {:.0f} ms",
              stats.restored_keyframes, stats.restored_map_points, stats.restored_results, stats.restored_merges,
              config.state_dir, std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  }

  // Whether the restored batches may go out now; publishes the restored results when so.
  bool release_restored(double t) {
    std::vector<transport::MergeResultMsg> out;
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (restored_peer_heard_at < 0 && !peers.peers().empty()) restored_peer_heard_at = t;
      const bool heard = restored_peer_heard_at >= 0 && t - restored_peer_heard_at >= 2.0 * config.daemon.status_period_s;
      if (!heard && t < config.daemon.peer_timeout_s) return false;
      hold_restored = false;
      for (const auto& r : restored_results) {
        auto cur = results.find(r.peer_id);
        if (cur != results.end() && cur->second.stamp == r.stamp) out.push_back(r);  // not replaced meanwhile
      }
      restored_results.clear();
    }
    for (const auto& r : out) transport->publish(r);
    log->info("state: published the restored descriptors and {} restored results", out.size());
    return true;
  }

  // A snapshot rewrites the whole map: on a large map, one every persist (2 s) would take
  // the service thread (heartbeats, sphere replies) and the disk. Each save waits this many
  // times the last one's duration, so snapshots take at most ~10 % of the service thread;
  // a stop (running false) always saves.
  static constexpr double kSnapshotDutyFactor = 10.0;
  // A failed write (disk full, read-only) is retried after this long (s), not at every
  // persist, which would log an error every 2 s.
  static constexpr double kSnapshotRetryS = 30.0;
  double next_snapshot_time = 0.0;

  void save_snapshot_if_changed() {
    if (running && now() < next_snapshot_time) return;
    Snapshot s;
    const auto t0 = Clock::now();
    {
      std::shared_lock<std::shared_mutex> lock(map_mutex);
      if (snapshot_saved && own.keyframes.size() == snapshot_keyframes) return;
      s.keyframes = own.keyframes;
      s.map_points = own.map.points();
      s.sensor = snapshot_sensor;
    }
    s.robot_id = config.robot_id;
    s.backend = descriptor_identity(backend->name(), config.merge.descriptor);
    s.voxel_m = config.daemon.map_voxel_m;
    save_snapshot(config.state_dir, s);
    snapshot_keyframes = s.keyframes.size();
    snapshot_saved = true;
    const double took_s = std::chrono::duration<double>(Clock::now() - t0).count();
    next_snapshot_time = now() + kSnapshotDutyFactor * took_s;
    std::error_code ec;
    const auto bytes = std::filesystem::file_size(config.state_dir + "/" + kSnapshotFile, ec);
    log->debug("state: snapshot of {} keyframes and {} map points, {} bytes in {:.1f} ms", s.keyframes.size(),
               s.map_points.size(), ec ? 0 : bytes, took_s * 1e3);
    std::lock_guard<std::mutex> lock(mutex);
    ++stats.snapshots_saved;
    stats.snapshot_bytes = ec ? 0 : static_cast<uint64_t>(bytes);
    stats.snapshot_save_ms = took_s * 1e3;
  }

  // ---- persist thread ---------------------------------------------------------------

  void persist_loop() {
    while (running) {
      {
        std::unique_lock<std::mutex> lock(mutex);
        persist_cv.wait_for(lock, std::chrono::seconds(2), [&] { return !running || state_dirty; });
        if (!running) break;
        state_dirty = false;
      }
      persist();
    }
  }

  DaemonStats stats_snapshot_locked() const {
    DaemonStats s = stats;
    s.keyframes_rejected = keyframes_rejected;
    const SphereServerCounters sc = spheres.counters();
    s.sphere_requests_served = sc.served;
    s.submap_bytes_sent = sc.bytes_sent;
    s.sphere_requests_coalesced = sc.coalesced;
    s.sphere_requests_replaced = sc.replaced;
    s.sphere_radius_clamped = sc.radius_clamped;
    const auto tc = transport->counters();
    s.transport_handler_faults = tc.handler_faults;
    s.transport_dropped = tc.dropped;
    if (config.transport.security.counters)
      s.security_identity_mismatch = config.transport.security.counters->identity_mismatch.load();
    return s;
  }

  std::string state_json() const {
    nlohmann::json j;
    std::lock_guard<std::mutex> lock(mutex);
    j["robot_id"] = config.robot_id;
    j["version"] = FRAME_VERSION;
    j["instance"] = instance;
    j["backend"] = backend->name();
    j["transport"] = transport->backend();
    j["stamp"] = wall_seconds();
    j["keyframes"] = stats.keyframes;
    j["map_points"] = stats.map_points;
    j["id_collision"] = peers.own_id_collision();
    j["results"] = nlohmann::json::array();
    for (const auto& [id, r] : results) j["results"].push_back(result_json(r));
    j["peers"] = nlohmann::json::array();
    for (const auto& [id, p] : peers.peers())
      j["peers"].push_back({{"robot", id}, {"state", to_string(p.state)}, {"reason", p.reason},
                            {"version", p.version}, {"backend", p.backend}, {"keyframes", p.descriptors.size()},
                            {"map_points", p.map_points}, {"merges", p.merges},
                            {"participant", identity.holder(id)}});
    j["merges"] = nlohmann::json::array();
    for (const auto& r : records) {
      j["merges"].push_back({{"peer", r.result.peer_id}, {"status", r.result.status}, {"published", r.published},
                             {"trigger", r.trigger}, {"latency_ms", r.latency_ms}, {"merge_ms", r.merge_ms},
                             {"descriptor_bytes", r.descriptor_bytes}, {"submap_bytes", r.submap_bytes},
                             {"own_keyframes", r.own_keyframes}, {"peer_keyframes", r.peer_keyframes},
                             {"own_map_points", r.own_map_points}, {"peer_map_points", r.peer_map_points},
                             {"sphere_requests", r.sphere_requests}, {"sphere_answered", r.sphere_answered},
                             {"reason", r.reason}, {"breakdown_ms", breakdown_json(r.breakdown)}});
      if (r.decision) j["merges"].back()["decision"] = decision_json(*r.decision);
    }
    const DaemonStats s = stats_snapshot_locked();
    nlohmann::json dropped = nlohmann::json::object();
    for (size_t k = 0; k < static_cast<size_t>(MessageKind::count); ++k)
      for (size_t r = 0; r < static_cast<size_t>(DropReason::count); ++r)
        if (s.dropped[k][r] > 0)
          dropped[to_string(static_cast<MessageKind>(k))][to_string(static_cast<DropReason>(r))] = s.dropped[k][r];
    j["stats"] = {{"descriptor_bytes_sent", s.descriptor_bytes_sent},
                  {"submap_bytes_sent", s.submap_bytes_sent},
                  {"submap_bytes_received", s.submap_bytes_received},
                  {"sphere_requests_served", s.sphere_requests_served},
                  {"sphere_requests_coalesced", s.sphere_requests_coalesced},
                  {"sphere_requests_replaced", s.sphere_requests_replaced},
                  {"sphere_radius_clamped", s.sphere_radius_clamped},
                  {"merges", s.merges},
                  {"merge_faults", s.merge_faults},
                  {"merges_given_up", s.merges_given_up},
                  {"silent_participants", s.silent_participants},
                  {"results_published", s.results_published},
                  {"keyframes_rejected", s.keyframes_rejected},
                  {"transport_handler_faults", s.transport_handler_faults},
                  {"transport_dropped", s.transport_dropped},
                  {"security_identity_mismatch", s.security_identity_mismatch},
                  {"dropped", dropped}};
    return j.dump(1);
  }

  void persist() {
    if (config.state_dir.empty()) return;
    try {
      std::filesystem::create_directories(config.state_dir);
      // A snapshot that cannot be written (disk full) must not keep results.json from
      // being written, hence its own try.
      try {
        save_snapshot_if_changed();
      } catch (const std::exception& e) {
        next_snapshot_time = now() + kSnapshotRetryS;
        log->error("cannot write {}/{}: {}; retrying in {:.0f} s", config.state_dir, kSnapshotFile, e.what(),
                   kSnapshotRetryS);
      }
      write_file_atomic(config.state_dir + "/" + kResultsFile, state_json());
    } catch (const std::exception& e) {
      log->error("cannot write {}/{}: {}", config.state_dir, kResultsFile, e.what());
    }
  }
};

Daemon::Daemon(DaemonConfig config, std::unique_ptr<transport::Transport> transport)
    : config_(std::move(config)), instance_(random_instance()) {
  if (!transport) throw std::invalid_argument("Daemon: no transport");
  impl_ = std::make_unique<Impl>(config_, instance_, std::move(transport));
}

Daemon::~Daemon() { stop(); }

void Daemon::start() {
  if (impl_->running.exchange(true)) return;
  impl_->spheres.start();  // before the transport: a request may come with the first sample
  impl_->transport->start(impl_->handlers());
  impl_->ingest_thread = std::thread([this] { impl_->ingest_loop(); });
  impl_->heartbeat_thread = std::thread([this] { impl_->heartbeat_loop(); });
  impl_->persist_thread = std::thread([this] { impl_->persist_loop(); });
  for (int i = 0; i < config_.daemon.merge_workers; ++i)
    impl_->merge_threads.emplace_back([this] { impl_->merge_loop(); });
  impl_->log->info("framed {} started: robot {}, {} transport, domain {}, descriptor {}", FRAME_VERSION,
                   config_.robot_id, impl_->transport->backend(), config_.transport.domain_id, impl_->backend->name());
}

void Daemon::stop() {
  if (!impl_ || !impl_->running.exchange(false)) return;
  impl_->client.cancel();
  {
    std::lock_guard<std::mutex> l1(impl_->ingest_mutex);
    impl_->ingest_cv.notify_all();
  }
  {
    std::lock_guard<std::mutex> l2(impl_->mutex);
    impl_->heartbeat_cv.notify_all();
    impl_->merge_cv.notify_all();
    impl_->persist_cv.notify_all();
  }
  impl_->spheres.stop();
  for (auto* t : {&impl_->ingest_thread, &impl_->heartbeat_thread, &impl_->persist_thread})
    if (t->joinable()) t->join();
  for (auto& t : impl_->merge_threads)
    if (t.joinable()) t.join();
  impl_->merge_threads.clear();
  impl_->transport->stop();
  impl_->persist();
  impl_->log->info("stopped");
}

void Daemon::add_keyframe(Cloud scan, const Pose& T_map_sensor, double stamp, const SensorInfo* sensor) {
  if (const auto why = pose_problem(T_map_sensor))
    throw std::invalid_argument(std::string("add_keyframe: ") + describe(*why));
  QueuedKeyframe k{std::move(scan), T_map_sensor, stamp, std::nullopt};
  if (sensor) k.sensor = *sensor;
  impl_->enqueue_keyframe(std::move(k));
}

bool Daemon::wait_ingested(double timeout_s) const {
  std::unique_lock<std::mutex> lock(impl_->ingest_mutex);
  return impl_->ingest_cv.wait_for(lock, std::chrono::duration<double>(timeout_s), [&] {
    return impl_->ingest_queue.empty() && impl_->ingest_busy == 0;
  });
}

DaemonStats Daemon::stats() const {
  DaemonStats s;
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    s = impl_->stats_snapshot_locked();
  }
  std::lock_guard<std::mutex> lock(impl_->ingest_mutex);
  s.queued_keyframes = impl_->ingest_queue.size();
  return s;
}

std::vector<PeerInfo> Daemon::peers() const {
  std::vector<PeerInfo> out;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  for (const auto& [id, p] : impl_->peers.peers()) {
    PeerInfo copy = p;
    copy.descriptors.clear();
    // Keep the count visible: the copy's map is empty, so report it through status_keyframes
    // when the heartbeat has not said more.
    copy.status_keyframes = std::max<uint32_t>(copy.status_keyframes, static_cast<uint32_t>(p.descriptors.size()));
    out.push_back(std::move(copy));
  }
  return out;
}

std::vector<transport::MergeResultMsg> Daemon::results() const {
  std::vector<transport::MergeResultMsg> out;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  for (const auto& [id, r] : impl_->results) out.push_back(r);
  return out;
}

std::vector<MergeRecord> Daemon::merge_log() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->records;
}

std::vector<transport::MergeResultMsg> Daemon::swarm_results() const {
  std::vector<transport::MergeResultMsg> out;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  for (const auto& [k, r] : impl_->swarm) out.push_back(r);
  return out;
}

Cloud Daemon::map_points() const {
  std::shared_lock<std::shared_mutex> lock(impl_->map_mutex);
  return impl_->own.map.points();
}

void Daemon::set_on_merge(std::function<void(const MergeRecord&)> f) { impl_->on_merge = std::move(f); }

std::string Daemon::state_json() const { return impl_->state_json(); }

}  // namespace frame::daemon
