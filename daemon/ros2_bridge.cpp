#include "daemon/ros2_bridge.hpp"

#include "core/submap/voxel.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>
#include <variant>

namespace frame::daemon {

namespace r2 = transport::ros2;

static_assert(static_cast<size_t>(r2::CloudError::no_valid_point) + 1 == std::tuple_size<decltype(Ros2BridgeStats::cloud_errors)>::value,
              "Ros2BridgeStats::cloud_errors has one counter a CloudError");
static_assert(static_cast<size_t>(r2::PoseError::bad_quaternion) + 1 == std::tuple_size<decltype(Ros2BridgeStats::pose_errors)>::value,
              "Ros2BridgeStats::pose_errors has one counter a PoseError");

uint64_t Ros2BridgeStats::dropped() const {
  uint64_t n = queue_full + no_pose + pair_queue_full + rejected;
  for (auto v : cloud_errors) n += v;
  for (auto v : pose_errors) n += v;
  return n;
}

std::string expand_frame(const std::string& pattern, const std::string& robot, const std::string& peer) {
  std::string out;
  for (size_t i = 0; i < pattern.size();) {
    if (pattern.compare(i, 7, "{robot}") == 0) {
      out += robot;
      i += 7;
    } else if (pattern.compare(i, 6, "{peer}") == 0) {
      out += peer;
      i += 6;
    } else {
      out += pattern[i++];
    }
  }
  return out;
}

r2::TFMessage tf_of(const std::vector<transport::MergeResultMsg>& results, const Ros2Config& c,
                    const std::string& robot_id) {
  r2::TFMessage m;
  for (const auto& r : results) {
    if (r.status != "merged" && r.status != "composed") continue;
    Pose T = Pose::Identity();
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) T.linear()(i, j) = r.T_own_peer[i * 4 + j];
      T.translation()(i) = r.T_own_peer[i * 4 + 3];
    }
    const r2::PoseMsg p = r2::from_pose(T);  // p_own = T * p_peer: the peer frame in the own
    r2::TransformStamped t;
    t.header.stamp = r2::from_seconds(r.stamp);
    t.header.frame_id = expand_frame(c.map_frame, robot_id, r.peer_id);
    t.child_frame_id = expand_frame(c.peer_map_frame, robot_id, r.peer_id);
    t.translation = p.position;
    t.rotation = p.orientation;
    m.transforms.push_back(std::move(t));
  }
  return m;
}

namespace {

// A pose, from either message type.
struct PoseSample {
  double stamp;
  r2::PoseMsg pose;
};
using Event = std::variant<r2::PointCloud2, PoseSample>;

// Clouds queued for the worker: a 128-beam scan is ~4-8 MB; the worker keeps up at 10 Hz
// (bench/bench_ros2_ingest.cpp), so this is slack for a burst, not a buffer.
constexpr size_t kMaxQueuedClouds = 4;
constexpr size_t kMaxQueuedPoses = 2000;
// How often the worker looks at the daemon's results for tf (s).
constexpr double kTfCheckPeriodS = 0.5;
// How often a summary of the counters is logged, when they changed (s).
constexpr double kSummaryPeriodS = 60.0;

bool log_this_one(uint64_t n) { return n <= 3 || n % 100 == 0; }

}  // namespace

struct Ros2Bridge::Impl {
  Impl(Daemon& d, const DaemonConfig& c)
      : daemon(d),
        config(c),
        rc(c.ros2),
        map_frame(expand_frame(c.ros2.map_frame, c.robot_id)),
        pairer(r2::PairingConfig{c.ros2.stamp_tolerance_s}),
        selector(r2::KeyframeThresholds{c.ros2.keyframe_distance_m, c.ros2.keyframe_angle_deg}) {
    limits.max_points = static_cast<uint64_t>(c.ros2.max_cloud_points);
    r2::NodeConfig nc;
    nc.backend = rc.backend;
    nc.domain_id = rc.domain_id;
    nc.interfaces = c.transport.interfaces;
    nc.shared_memory = c.transport.shared_memory;
    nc.name = "framed-" + c.robot_id + "-ros2";
    node = r2::make_node(nc);
    if (!rc.tf_topic.empty()) node->advertise_tf(r2::dds_topic(rc.tf_topic), r2::tf_static_qos());
    if (!rc.map_topic.empty()) node->advertise_cloud(r2::dds_topic(rc.map_topic), r2::Qos{true, false, 1});
    if (c.input.source == "ros2") {
      node->subscribe(r2::dds_topic(rc.cloud_topic), r2::Qos{rc.cloud_reliable, false, 2},
                      std::function<void(r2::PointCloud2&&)>([this](r2::PointCloud2&& m) { push(std::move(m)); }));
      const r2::Qos pq{rc.pose_reliable, false, 50};
      if (rc.pose_type == "odometry")
        node->subscribe(r2::dds_topic(rc.pose_topic), pq, std::function<void(r2::Odometry&&)>([this](r2::Odometry&& m) {
                          push(PoseSample{r2::to_seconds(m.header.stamp), m.pose});
                        }));
      else
        node->subscribe(r2::dds_topic(rc.pose_topic), pq,
                        std::function<void(r2::PoseStamped&&)>([this](r2::PoseStamped&& m) {
                          push(PoseSample{r2::to_seconds(m.header.stamp), m.pose});
                        }));
    }
  }

  // DDS receive thread: queue and return. Nothing here throws past the node's catch.
  void push(Event&& e) {
    std::lock_guard<std::mutex> lock(mutex);
    if (std::holds_alternative<r2::PointCloud2>(e)) {
      ++stats.clouds_received;
      if (clouds_queued >= kMaxQueuedClouds) {
        for (auto it = queue.begin(); it != queue.end(); ++it)
          if (std::holds_alternative<r2::PointCloud2>(*it)) {
            queue.erase(it);
            --clouds_queued;
            ++stats.queue_full;
            break;
          }
      }
      ++clouds_queued;
    } else {
      ++stats.poses_received;
      if (queue.size() - clouds_queued >= kMaxQueuedPoses) {  // the worker is far behind
        ++stats.queue_full;
        return;
      }
    }
    queue.push_back(std::move(e));
    cv.notify_one();
  }

  void run() {
    auto last_tf_check = std::chrono::steady_clock::now() - std::chrono::hours(1);
    auto last_map = std::chrono::steady_clock::now();
    auto last_summary = std::chrono::steady_clock::now();
    uint64_t summarised = 0;
    while (true) {
      std::deque<Event> batch;
      {
        std::unique_lock<std::mutex> lock(mutex);
        cv.wait_for(lock, std::chrono::milliseconds(50), [&] { return stop_flag || !queue.empty(); });
        if (stop_flag) {
          lock.unlock();
          summarise(summarised);
          return;
        }
        batch.swap(queue);
        clouds_queued = 0;
      }
      for (auto& e : batch) {
        try {
          handle(e);
        } catch (const std::exception& ex) {
          spdlog::error("ros2 bridge: {}", ex.what());
        }
      }
      const auto now = std::chrono::steady_clock::now();
      if (!rc.tf_topic.empty() && now - last_tf_check >= std::chrono::duration<double>(kTfCheckPeriodS)) {
        last_tf_check = now;
        publish_tf();
      }
      if (!rc.map_topic.empty() && now - last_map >= std::chrono::duration<double>(rc.map_period_s)) {
        last_map = now;
        publish_map();
      }
      if (now - last_summary >= std::chrono::duration<double>(kSummaryPeriodS)) {
        last_summary = now;
        summarise(summarised);
      }
    }
  }

  void handle(Event& e) {
    if (auto* p = std::get_if<PoseSample>(&e)) {
      Pose T;
      const r2::PoseError why = r2::to_pose(p->pose, T);
      if (why != r2::PoseError::none) {
        const uint64_t n = bump_pose(why);
        if (log_this_one(n)) spdlog::warn("ros2 bridge: pose dropped: {} (drop {} of this reason)", r2::to_string(why), n);
        return;
      }
      if (!std::isfinite(p->stamp)) return;
      for (auto& pair : pairer.add_pose(p->stamp, T)) take(pair);
    } else {
      auto& cloud = std::get<r2::PointCloud2>(e);
      const double stamp = r2::to_seconds(cloud.header.stamp);
      for (auto& pair : pairer.add_cloud(stamp, std::move(cloud))) take(pair);
    }
    std::lock_guard<std::mutex> lock(mutex);
    stats.no_pose = pairer.dropped(r2::PairDrop::no_pose);
    stats.pair_queue_full = pairer.dropped(r2::PairDrop::queue_full);
  }

  uint64_t bump_pose(r2::PoseError why) {
    std::lock_guard<std::mutex> lock(mutex);
    return ++stats.pose_errors[static_cast<size_t>(why)];
  }

  void take(r2::PosePairer<r2::PointCloud2>::Pair& pair) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.paired;
    }
    if (!selector.due(pair.pose)) {
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.not_moved;
      return;
    }
    r2::DecodedCloud d = r2::decode_xyz(pair.cloud, limits);
    if (!d.problem.ok()) {
      uint64_t n;
      {
        std::lock_guard<std::mutex> lock(mutex);
        n = ++stats.cloud_errors[static_cast<size_t>(d.problem.error)];
      }
      if (log_this_one(n))
        spdlog::warn("ros2 bridge: cloud at {:.3f} dropped: {} (value {}, limit {}; drop {} of this reason)", pair.stamp,
                     r2::to_string(d.problem.error), d.problem.value, d.problem.limit, n);
      return;
    }
    if (rc.cloud_frame == "map") r2::to_sensor_frame(d.points, pair.pose);
    try {
      daemon.add_keyframe(std::move(d.points), pair.pose, pair.stamp);
    } catch (const std::exception& ex) {
      std::lock_guard<std::mutex> lock(mutex);
      if (log_this_one(++stats.rejected)) spdlog::warn("ros2 bridge: keyframe refused by the daemon: {}", ex.what());
      return;
    }
    selector.taken(pair.pose);
    last_stamp = pair.stamp;
    std::lock_guard<std::mutex> lock(mutex);
    ++stats.keyframes;
  }

  void publish_tf() {
    r2::TFMessage m = tf_of(daemon.results(), rc, config.robot_id);
    if (m.transforms.empty()) return;
    // Unchanged: nothing to send (transient-local keeps the last one for late joiners).
    bool same = m.transforms.size() == last_tf.transforms.size();
    for (size_t i = 0; same && i < m.transforms.size(); ++i) {
      const auto &a = m.transforms[i], &b = last_tf.transforms[i];
      same = a.child_frame_id == b.child_frame_id && a.translation.x == b.translation.x &&
             a.translation.y == b.translation.y && a.translation.z == b.translation.z && a.rotation.x == b.rotation.x &&
             a.rotation.y == b.rotation.y && a.rotation.z == b.rotation.z && a.rotation.w == b.rotation.w;
    }
    if (same) return;
    try {
      node->publish(r2::dds_topic(rc.tf_topic), m);
      last_tf = std::move(m);
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.tf_published;
    } catch (const std::exception& ex) {
      fault("tf", ex.what());
    }
  }

  // Every period, changed or not: a volatile subscriber (RViz) that joins later gets the
  // map within one period. Rebuilt only when the daemon's map grew.
  void publish_map() {
    const Cloud pts = daemon.map_points();
    if (pts.empty()) return;
    if (pts.size() != last_map_size) {
      last_map_size = pts.size();
      VoxelMap thin(rc.map_voxel_m);
      thin.insert(pts);
      r2::Header h;
      h.stamp = r2::from_seconds(last_stamp);
      h.frame_id = map_frame;
      map_msg = r2::encode_xyz(thin.points(), h);
    }
    try {
      node->publish(r2::dds_topic(rc.map_topic), map_msg);
      std::lock_guard<std::mutex> lock(mutex);
      ++stats.maps_published;
    } catch (const std::exception& ex) {
      fault("map", ex.what());
    }
  }

  void summarise(uint64_t& last_total) {
    Ros2BridgeStats s;
    {
      std::lock_guard<std::mutex> lock(mutex);
      s = stats;
    }
    const uint64_t total = s.clouds_received + s.poses_received;
    if (total == last_total) return;
    last_total = total;
    std::string reasons;
    for (size_t e = 1; e < s.cloud_errors.size(); ++e)
      if (s.cloud_errors[e]) reasons += fmt::format(" {} {}", r2::to_string(static_cast<r2::CloudError>(e)), s.cloud_errors[e]);
    for (size_t e = 1; e < s.pose_errors.size(); ++e)
      if (s.pose_errors[e]) reasons += fmt::format(" pose_{} {}", r2::to_string(static_cast<r2::PoseError>(e)), s.pose_errors[e]);
    if (s.no_pose) reasons += fmt::format(" no_pose {}", s.no_pose);
    if (s.queue_full + s.pair_queue_full) reasons += fmt::format(" queue_full {}", s.queue_full + s.pair_queue_full);
    if (s.rejected) reasons += fmt::format(" rejected {}", s.rejected);
    spdlog::info("ros2 bridge: {} clouds, {} poses, {} paired, {} keyframes, {} not moved enough; dropped {}{}{}",
                 s.clouds_received, s.poses_received, s.paired, s.keyframes, s.not_moved, s.dropped(),
                 reasons.empty() ? "" : ":", reasons);
  }

  void fault(const char* what, const char* why) {
    uint64_t n;
    {
      std::lock_guard<std::mutex> lock(mutex);
      n = ++stats.publish_faults;
    }
    if (log_this_one(n)) spdlog::error("ros2 bridge: publishing the {} failed: {}", what, why);
  }

  Daemon& daemon;
  const DaemonConfig& config;
  const Ros2Config rc;
  const std::string map_frame;
  r2::CloudLimits limits;
  r2::PosePairer<r2::PointCloud2> pairer;  // worker thread only
  r2::KeyframeSelector selector;           // worker thread only
  r2::TFMessage last_tf;
  size_t last_map_size = 0;
  r2::PointCloud2 map_msg;
  double last_stamp = 0.0;

  mutable std::mutex mutex;
  std::condition_variable cv;
  std::deque<Event> queue;
  size_t clouds_queued = 0;
  bool stop_flag = false;
  Ros2BridgeStats stats;
  std::thread worker;
  std::unique_ptr<r2::Node> node;  // last member: destroyed first, its callbacks use the rest
};

Ros2Bridge::Ros2Bridge(Daemon& daemon, const DaemonConfig& config) : impl_(std::make_unique<Impl>(daemon, config)) {}

Ros2Bridge::~Ros2Bridge() { stop(); }

void Ros2Bridge::start() {
  if (impl_->worker.joinable()) return;
  impl_->worker = std::thread([this] { impl_->run(); });
  spdlog::info("ros2 bridge: {} on ROS domain {}{}", impl_->node->backend(), impl_->rc.domain_id,
               impl_->config.input.source == "ros2"
                   ? ", clouds " + r2::dds_topic(impl_->rc.cloud_topic) + " + poses " + r2::dds_topic(impl_->rc.pose_topic)
                   : std::string());
}

void Ros2Bridge::stop() {
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->stop_flag = true;
    impl_->cv.notify_all();
  }
  if (impl_->worker.joinable()) impl_->worker.join();
}

Ros2BridgeStats Ros2Bridge::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  Ros2BridgeStats s = impl_->stats;
  s.receive_faults = impl_->node->counters().receive_faults + impl_->node->counters().implausible;
  return s;
}

}  // namespace frame::daemon
