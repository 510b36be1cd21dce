// The daemon end to end on the in-process transport (fast, no DDS): heartbeat and
// descriptor batches, sphere requests answered and timed out, id collisions, incompatible
// peers, lost peers, and three simulated robots merging with each other.
#include "daemon/daemon.hpp"
#include "sim/simulate.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/submap_codec.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <thread>

using namespace frame;
using namespace frame::daemon;

namespace {

// Distinct inproc domains per test: buses outlive transports.
int next_domain() {
  static std::atomic<int> d{100};
  return d++;
}

DaemonConfig config_for(const std::string& id, int domain) {
  DaemonConfig c;
  c.robot_id = id;
  c.transport.backend = "inproc";
  c.transport.domain_id = domain;
  c.daemon.status_period_s = 0.1;
  c.daemon.batch_period_s = 0.1;
  c.daemon.batch_size = 5;
  c.daemon.peer_timeout_s = 1.0;
  c.daemon.min_keyframes = 5;
  c.daemon.submap_timeout_s = 0.3;
  c.daemon.submap_retries = 1;
  return c;
}

std::unique_ptr<Daemon> make_daemon(const DaemonConfig& c) {
  return std::make_unique<Daemon>(c, transport::make_transport(c.transport));
}

template <class F>
bool eventually(F f, double timeout_s) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return f();
}

using frame::test::ring_scan;

Pose at(double x) {
  Pose T = Pose::Identity();
  T.translation() = Eigen::Vector3d(x, 0, 0);
  return T;
}

const PeerInfo* peer(const std::vector<PeerInfo>& ps, const std::string& id) {
  for (const auto& p : ps)
    if (p.robot_id == id) return &p;
  return nullptr;
}

SensorInfo test_sensor() {
  SensorInfo s;
  s.beams = 5;
  s.vfov_min_deg = -15;
  s.vfov_max_deg = 15;
  s.estimated = false;
  return s;
}

// A raw participant on the bus, to play a misbehaving or foreign peer.
struct RawPeer {
  std::unique_ptr<transport::Transport> t;
  std::mutex m;
  std::vector<transport::SubmapChunk> chunks;
  std::vector<transport::Status> statuses;
  std::vector<transport::DescriptorBatch> batches;
  explicit RawPeer(int domain) {
    transport::TransportConfig c;
    c.backend = "inproc";
    c.domain_id = domain;
    t = transport::make_transport(c);
    transport::Handlers h;
    h.on_submap_chunk = [this](const transport::SubmapChunk& c, const transport::Origin&) {
      std::lock_guard<std::mutex> l(m);
      chunks.push_back(c);
    };
    h.on_status = [this](const transport::Status& s, const transport::Origin&) {
      std::lock_guard<std::mutex> l(m);
      statuses.push_back(s);
    };
    h.on_descriptors = [this](const transport::DescriptorBatch& b, const transport::Origin&) {
      std::lock_guard<std::mutex> l(m);
      batches.push_back(b);
    };
    t->start(h);
  }
  ~RawPeer() { t->stop(); }
};

}  // namespace

// A participant that only listens (as a peer stuck in a DDS Security handshake looks) is
// reported once, three peer timeouts after it appeared; a daemon that speaks is not.
TEST(DaemonInproc, AParticipantThatNeverSpeaksIsReportedOnce) {
  const int domain = next_domain();
  DaemonConfig ca = config_for("a", domain);
  ca.daemon.peer_timeout_s = 0.3;  // reported after 0.9 s
  auto a = make_daemon(ca);
  a->start();
  auto b = make_daemon(config_for("b", domain));
  b->start();
  RawPeer listener(domain);
  EXPECT_TRUE(eventually([&] { return a->stats().silent_participants == 1; }, 10.0));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  EXPECT_EQ(a->stats().silent_participants, 1u) << "reported twice, or the speaking daemon b reported";
  EXPECT_EQ(nlohmann::json::parse(a->state_json())["stats"]["silent_participants"], 1);
  b->stop();
  a->stop();
}

TEST(DaemonInproc, HeartbeatDescriptorsAndSphereReplies) {
  const int domain = next_domain();
  auto a = make_daemon(config_for("a", domain));
  a->start();
  RawPeer raw(domain);
  const SensorInfo s = test_sensor();
  for (int k = 0; k < 12; ++k) a->add_keyframe(ring_scan(k * 0.1), at(k * 0.5), k, &s);
  ASSERT_TRUE(a->wait_ingested(30.0));
  EXPECT_EQ(a->stats().keyframes, 12u);
  EXPECT_GT(a->stats().map_points, 1000u);

  // Heartbeat and batches reach a participant.
  ASSERT_TRUE(eventually([&] {
    std::lock_guard<std::mutex> l(raw.m);
    size_t n = 0;
    for (const auto& b : raw.batches) n += b.keyframes.size();
    return n == 12 && !raw.statuses.empty() && raw.statuses.back().keyframes == 12;
  }, 5.0));
  {
    std::lock_guard<std::mutex> l(raw.m);
    EXPECT_EQ(raw.statuses.back().robot_id, "a");
    EXPECT_EQ(raw.statuses.back().version, FRAME_VERSION);
    EXPECT_EQ(raw.statuses.back().instance, a->instance());
    EXPECT_EQ(raw.batches.back().backend, "fourier");
  }

  // A sphere request is answered with checksummed chunks that reassemble to the sphere.
  transport::SubmapRequest req;
  req.requester = "raw";
  req.responder = "a";
  req.request_id = 77;
  req.keyframe = 4;
  req.radius = 5.0f;
  raw.t->publish(req);
  transport::SubmapReassembler re(77);
  ASSERT_TRUE(eventually([&] {
    std::lock_guard<std::mutex> l(raw.m);
    for (const auto& c : raw.chunks) re.add(c);
    return re.complete();
  }, 5.0));
  const Cloud pts = re.points();
  EXPECT_GT(pts.size(), 100u);
  for (const auto& p : pts) EXPECT_LE((p.cast<double>() - Eigen::Vector3d(2.0, 0, 0)).norm(), 5.0 + 0.01);
  EXPECT_EQ(a->stats().sphere_requests_served, 1u);
  // What it counts is what it sent: the wire bytes of the chunks (coded, fewer than 6 a point).
  size_t sent = 0;
  {
    std::lock_guard<std::mutex> l(raw.m);
    for (const auto& c : raw.chunks) sent += transport::wire_bytes(c);
  }
  EXPECT_EQ(a->stats().submap_bytes_sent, sent);
  EXPECT_LT(a->stats().submap_bytes_sent, pts.size() * 6);
  a->stop();
}

TEST(DaemonInproc, TwoDaemonsDiscoverAndMergeAttempt) {
  const int domain = next_domain();
  auto a = make_daemon(config_for("a", domain));
  auto b = make_daemon(config_for("b", domain));
  std::atomic<int> merges_a{0};
  a->set_on_merge([&](const MergeRecord&) { ++merges_a; });
  a->start();
  b->start();
  const SensorInfo s = test_sensor();
  for (int k = 0; k < 8; ++k) {
    a->add_keyframe(ring_scan(k * 0.2), at(k), k, &s);
    b->add_keyframe(ring_scan(k * 0.2 + 0.05), at(k + 0.3), k, &s);
  }
  ASSERT_TRUE(eventually([&] { return merges_a > 0; }, 30.0)) << "discovery triggers a merge";
  const auto log = a->merge_log();
  ASSERT_FALSE(log.empty());
  EXPECT_EQ(log[0].trigger, "discovery");
  EXPECT_EQ(log[0].result.peer_id, "b");
  EXPECT_GT(log[0].descriptor_bytes, 0u);
  EXPECT_GT(log[0].sphere_requests, 0) << "merge_maps asked b for spheres";
  EXPECT_EQ(log[0].sphere_requests, log[0].sphere_answered) << "b answered every sphere request";
  EXPECT_GT(log[0].submap_bytes, 0u);
  const auto* pb = peer(a->peers(), "b");
  ASSERT_NE(pb, nullptr);
  EXPECT_EQ(pb->state, PeerState::Active);
  // Every attempt is visible as a result (merged or no_overlap) keyed by the pair.
  ASSERT_EQ(a->results().size(), 1u);
  EXPECT_EQ(a->results()[0].peer_id, "b");
  a->stop();
  b->stop();
}

TEST(DaemonInproc, SilentPeerTimesOutAndIsLost) {
  const int domain = next_domain();
  auto cfg = config_for("a", domain);
  auto a = make_daemon(cfg);
  a->start();
  const SensorInfo s = test_sensor();
  for (int k = 0; k < 8; ++k) a->add_keyframe(ring_scan(k * 0.2), at(k), k, &s);
  ASSERT_TRUE(a->wait_ingested(30.0));
  {
    // A peer that publishes descriptors but never answers sphere requests, then goes silent.
    RawPeer raw(domain);
    auto backend = make_descriptor_backend(cfg.merge.descriptor);
    std::vector<KeyframeDescriptor> kds;
    for (int k = 0; k < 8; ++k) kds.push_back({k, at(k), backend->compute(ring_scan(k * 0.2), at(k), s)});
    transport::DescriptorBatch b = transport::encode_descriptor_batch(kds);
    b.robot_id = "mute";
    b.backend = "fourier";
    raw.t->publish(b);
    ASSERT_TRUE(eventually([&] { return !a->merge_log().empty(); }, 30.0));
    const auto rec = a->merge_log()[0];
    EXPECT_GT(rec.sphere_requests, 0);
    EXPECT_EQ(rec.sphere_answered, 0);
    EXPECT_EQ(rec.result.status, "no_overlap");
  }
  ASSERT_TRUE(eventually([&] {
    const auto* p = peer(a->peers(), "mute");
    return p && p->state == PeerState::Lost;
  }, 5.0));
  a->stop();
}

TEST(DaemonInproc, IdCollisionAndIncompatiblePeersAreNotMerged) {
  const int domain = next_domain();
  auto a1 = make_daemon(config_for("a", domain));
  auto a2 = make_daemon(config_for("a", domain));
  auto odd_cfg = config_for("odd", domain);
  a1->start();
  a2->start();
  RawPeer raw(domain);
  transport::Status st;
  st.robot_id = "old";
  st.version = "0.0.1";
  st.descriptor_backend = "fourier";
  st.instance = 5;
  transport::Status st2 = st;
  st2.robot_id = "other-backend";
  st2.version = FRAME_VERSION;
  st2.descriptor_backend = "oreos";
  // Pretend "old" is from another major version.
  st.version = "999.0.0";
  for (int i = 0; i < 3; ++i) {
    raw.t->publish(st);
    raw.t->publish(st2);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_TRUE(eventually([&] {
    const auto ps = a1->peers();
    const auto* o = peer(ps, "old");
    const auto* ob = peer(ps, "other-backend");
    return o && ob && o->state == PeerState::Incompatible && ob->state == PeerState::Incompatible;
  }, 5.0));
  EXPECT_EQ(peer(a1->peers(), "a"), nullptr) << "a daemon never takes its own id as a peer";
  ASSERT_TRUE(eventually([&] { return a1->state_json().find("\"id_collision\": true") != std::string::npos; }, 5.0))
      << a1->state_json();
  a1->stop();
  a2->stop();
}

// Three simulated robots (different LiDARs) on one bus: every daemon ends with a T12 for
// every peer, close to the ground truth.
// input.source dds: a SLAM process (or a bridge) publishes the robot's keyframes on
// frame/keyframes. The daemon takes its own robot's, and drops with a logged error what
// would corrupt its map: a pose that is not a rigid motion, points that are not triples.
TEST(DaemonInproc, KeyframesFromTheKeyframeTopic) {
  const int domain = next_domain();
  auto c = config_for("slam_robot", domain);
  c.transport.subscribe_keyframes = true;
  auto d = make_daemon(c);
  d->start();
  RawPeer slam(domain);
  auto msg = [](const std::string& id, int k, const Pose& T, const Cloud& scan) {
    transport::KeyframeMsg m;
    m.robot_id = id;
    m.keyframe = k;
    m.pose = to_pose12(T);
    m.stamp = k * 0.1;
    for (const auto& p : scan) m.xyz.insert(m.xyz.end(), {p.x(), p.y(), p.z()});
    return m;
  };
  for (int k = 0; k < 3; ++k) slam.t->publish(msg("slam_robot", k, at(k), ring_scan(0.1 * k)));
  slam.t->publish(msg("another_robot", 0, at(0), ring_scan(0)));  // not ours: ignored
  Pose sheared = at(4);
  sheared.linear()(0, 1) = 0.5;
  slam.t->publish(msg("slam_robot", 3, sheared, ring_scan(0.3)));
  Pose nan = at(5);
  nan.translation().x() = std::nan("");
  slam.t->publish(msg("slam_robot", 4, nan, ring_scan(0.4)));
  auto odd = msg("slam_robot", 5, at(6), ring_scan(0.5));
  odd.xyz.pop_back();
  slam.t->publish(odd);
  Cloud with_nan = ring_scan(0.6);
  with_nan[0].x() = std::nanf("");
  slam.t->publish(msg("slam_robot", 6, at(7), with_nan));  // kept, the bad point dropped

  EXPECT_TRUE(eventually([&] { return d->stats().keyframes == 4 && d->stats().keyframes_rejected == 3; }, 10.0))
      << "keyframes " << d->stats().keyframes << ", rejected " << d->stats().keyframes_rejected;
  EXPECT_TRUE(d->wait_ingested(5.0));
  EXPECT_EQ(d->stats().keyframes, 4u);
  EXPECT_THROW(d->add_keyframe(ring_scan(0), nan), std::invalid_argument);
  d->stop();
}

TEST(DaemonInproc, ThreeSimulatedRobotsMerge) {
  sim::SimConfig sc;
  sc.robots = 3;
  sc.keyframes = 120;
  sc.seed = 13;
  sc.sensors = {"vlp16", "os1-64", "vlp16-hires"};
  sc.overlap = 0.4;
  const sim::SimOutput simout = sim::simulate(sc);
  const int domain = next_domain();
  std::vector<std::unique_ptr<Daemon>> ds;
  for (int r = 0; r < 3; ++r) {
    auto c = config_for(simout.robots[r].name, domain);
    c.daemon.min_keyframes = 120;  // merge once the whole sequence is in
    c.daemon.submap_timeout_s = 2.0;
    ds.push_back(make_daemon(c));
    ds.back()->start();
  }
  for (size_t k = 0; k < 120; ++k)
    for (int r = 0; r < 3; ++r) {
      const auto& rb = simout.robots[r];
      SensorInfo s;
      s.beams = rb.lidar.beams;
      s.vfov_min_deg = rb.lidar.vfov_min_deg;
      s.vfov_max_deg = rb.lidar.vfov_max_deg;
      s.max_range_m = rb.lidar.max_range_m;
      s.estimated = false;
      ds[r]->add_keyframe(rb.scans[k].points, rb.poses[k], rb.times[k], &s);
    }
  // Every pair attempted (merged, composed or no_overlap); the accuracy of every merged or
  // composed result is checked below. That every pair merges is the swarm test's check
  // (tests/test_daemon_swarm.cpp), where the maps are merged as they grow.
  const bool all = eventually([&] {
    for (auto& d : ds)
      if (d->results().size() < 2) return false;
    return true;
  }, 60.0);
  size_t merged = 0;
  for (auto& d : ds)
    for (const auto& r : d->results()) merged += r.status == "merged" ? 1 : 0;
  EXPECT_GE(merged, 1u) << "no pair merged at all";
  for (int a = 0; a < 3; ++a)
    for (const auto& r : ds[a]->results()) {
      int b = -1;
      for (int i = 0; i < 3; ++i)
        if (simout.robots[i].name == r.peer_id) b = i;
      ASSERT_GE(b, 0);
      const Pose gt = sim::ground_truth_between(simout, a, b);
      const Pose T = from_pose12(r.T_own_peer);
      std::printf("%s <- %s: %s%s%s  t_err %.3f m  r_err %.3f deg\n", r.robot_id.c_str(), r.peer_id.c_str(),
                  r.status.c_str(), r.via.empty() ? "" : " via ", r.via.c_str(), translation_error(gt, T),
                  rotation_error_deg(gt, T));
      if (r.status == "merged" || r.status == "composed") {
        EXPECT_LT(translation_error(gt, T), 0.10) << r.robot_id << " <- " << r.peer_id;
        EXPECT_LT(rotation_error_deg(gt, T), 0.5) << r.robot_id << " <- " << r.peer_id;
      }
    }
  EXPECT_TRUE(all) << "not every daemon has a result for every peer";
  for (auto& d : ds) d->stop();
}
