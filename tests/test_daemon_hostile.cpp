// A hostile participant on the bus, written against the wire types as an attacker would:
// it forges statuses, results and descriptors under the honest robots' ids, sends
// malformed messages, floods sphere requests, and plays a robot that never answers. Two
// honest daemons must still merge, in their usual time, and publish only their own results.
#include "test_domain.hpp"
#include "daemon/daemon.hpp"
#include "daemon/swarm_view.hpp"
#include "transport/descriptor_wire.hpp"
#include "sim/simulate.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <thread>

#include <unistd.h>

using namespace frame;
using namespace frame::daemon;

namespace {

// inproc domains are per process; a DDS domain is this process's alone (test_domain.hpp).
int next_domain(const std::string& backend) {
  static std::atomic<int> d{400};
  if (backend == "inproc") return d++;
  return frame::test::claim_domain(0);
}

DaemonConfig config_for(const std::string& id, int domain, const std::string& backend) {
  DaemonConfig c;
  c.robot_id = id;
  c.transport.backend = backend;
  c.transport.domain_id = domain;
  c.daemon.status_period_s = 0.1;
  c.daemon.batch_period_s = 0.1;
  c.daemon.batch_size = 20;
  c.daemon.peer_timeout_s = 2.0;
  c.daemon.submap_timeout_s = 1.0;
  c.daemon.submap_retries = 1;
  return c;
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

SensorInfo sensor_of(const sim::SimRobot& rb) { return rb.lidar.sensor_info(); }

// Two simulated robots that merge (the test_daemon_inproc world), fed as a whole.
struct HonestPair {
  sim::SimOutput sim;
  std::unique_ptr<Daemon> a, b;
  HonestPair(int domain, const std::string& backend) {
    sim::SimConfig sc;
    sc.robots = 2;
    sc.keyframes = 120;
    sc.seed = 13;
    sc.sensors = {"vlp16", "os1-64"};
    sc.overlap = 0.4;
    sim = sim::simulate(sc);
    for (int r = 0; r < 2; ++r) {
      auto c = config_for(sim.robots[r].name, domain, backend);
      c.daemon.min_keyframes = 120;  // one merge, once the whole sequence is in
      auto d = std::make_unique<Daemon>(c, transport::make_transport(c.transport));
      (r == 0 ? a : b) = std::move(d);
    }
  }
  void start_and_feed() {
    a->start();
    b->start();
    for (size_t k = 0; k < 120; ++k)
      for (int r = 0; r < 2; ++r) {
        const auto& rb = sim.robots[r];
        const SensorInfo s = sensor_of(rb);
        (r == 0 ? a : b)->add_keyframe(rb.scans[k].points, rb.poses[k], rb.times[k], &s);
      }
  }
  std::string id(int r) const { return sim.robots[r].name; }
  // The direct merged result of robot r about the other, if any.
  std::optional<transport::MergeResultMsg> merged(int r) const {
    for (const auto& m : (r == 0 ? a : b)->results())
      if (m.status == "merged" && m.peer_id == id(1 - r)) return m;
    return std::nullopt;
  }
  void stop() {
    a->stop();
    b->stop();
  }
};

struct Attacker {
  std::unique_ptr<transport::Transport> t;
  std::atomic<int> chunks_seen{0};
  Attacker(int domain, const std::string& backend) {
    transport::TransportConfig c;
    c.backend = backend;
    c.domain_id = domain;
    c.participant_name = "attacker";
    t = transport::make_transport(c);
    transport::Handlers h;
    h.on_submap_chunk = [this](const transport::SubmapChunk&, const transport::Origin&) { ++chunks_seen; };
    t->start(h);
  }
  ~Attacker() { t->stop(); }
};

transport::Status status_as(const std::string& id, uint64_t instance) {
  transport::Status s;
  s.robot_id = id;
  s.version = FRAME_VERSION;
  s.descriptor_backend = "fourier";
  s.instance = instance;
  s.keyframes = 120;
  return s;
}

transport::MergeResultMsg result_as(const std::string& own, const std::string& peer) {
  transport::MergeResultMsg m;
  m.robot_id = own;
  m.peer_id = peer;
  m.status = "merged";
  Pose T = Pose::Identity();
  T.translation() = Eigen::Vector3d(123.0, -45.0, 6.0);  // far from any truth
  m.T_own_peer = to_pose12(T);
  m.rmse_m = 0.01;
  m.inlier_ratio = 0.99;
  m.min_eigenvalue = 5.0;
  m.stamp = 1.0;
  return m;
}

}  // namespace

class DaemonHostile : public ::testing::TestWithParam<std::string> {};

// Forgeries under the honest ids, malformed messages, and a sphere flood, all while the
// honest pair merges: the pair merges right, believes none of it, and counts each kind.
TEST_P(DaemonHostile, ForgeriesAndFloodsChangeNothing) {
  const std::string backend = GetParam();
  const int domain = next_domain(backend);
  HonestPair pair(domain, backend);
  pair.start_and_feed();
  auto evil = std::make_unique<Attacker>(domain, backend);
  const std::string A = pair.id(0), B = pair.id(1);
  ASSERT_TRUE(pair.a->wait_ingested(120.0));

  std::atomic<bool> stop{false};
  std::thread flood([&] {
    uint32_t id = 1;
    while (!stop) try {
      // Statuses under B's id with another instance: before, a "robot id collision".
      evil->t->publish(status_as(B, 0xBAD));
      // A forged result "A <- B" under B's id and one under A's own id.
      evil->t->publish(result_as(B, A));
      evil->t->publish(result_as(A, B));
      // A result about a robot that does not exist, one with NaN.
      evil->t->publish(result_as("evil", "ghost"));
      auto nan = result_as("evil", A);
      nan.rmse_m = std::numeric_limits<double>::quiet_NaN();
      evil->t->publish(nan);
      // Descriptors under B's id with a wrong q size, and as itself.
      transport::DescriptorBatch d;
      d.robot_id = B;
      d.backend = "fourier";
      d.batch = 9999;
      transport::KeyframeDescriptorMsg k;
      k.keyframe = 0;
      k.rotation = {0.0f, 0.0f, 0.0f, 1.0f};
      k.q_codes = {1, 2, 3};
      d.keyframes.push_back(k);
      evil->t->publish(d);
      d.robot_id = "evil";
      evil->t->publish(d);
      // A reply chunk claiming 2^32 - 1 chunks, addressed to A as if from B.
      transport::SubmapChunk c;
      c.requester = A;
      c.responder = B;
      c.request_id = id;
      c.chunk_count = 0xFFFFFFFFu;
      c.total_points = 0xFFFFFFFFu;
      evil->t->publish(c);
      // Sphere requests for a 500 m sphere, 50 a round.
      for (int i = 0; i < 50; ++i) {
        transport::SubmapRequest r;
        r.requester = "evil";
        r.responder = A;
        r.request_id = id++;
        r.keyframe = static_cast<int32_t>(id % 120);
        r.radius = 500.0f;
        evil->t->publish(r);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    } catch (const std::exception&) {
      // A writer blocked for kWriterMaxBlockingS and gave up: its history is full of samples
      // a reader has not acknowledged. With Fast DDS (all three participants in this
      // process) the attacker's request writer can stall so before any of its requests has
      // reached A, and stay stalled. An attacker whose writes stall starts again, as a new
      // participant.
      try {
        evil = std::make_unique<Attacker>(domain, backend);
      } catch (const std::exception&) {
      }
    }
  });

  const bool merged = eventually([&] { return pair.merged(0) && pair.merged(1); }, 120.0);
  // The flood goes on until A has received every kind of it (30 s at most): the honest pair
  // can merge before DDS has matched each of the attacker's writers, and a forgery A never
  // received proves nothing either way. The assertions below are on what A did with it.
  eventually([&] {
    const DaemonStats s = pair.a->stats();
    return s.dropped_of(MessageKind::status, DropReason::impostor) > 0 &&
           s.dropped_of(MessageKind::merge_result, DropReason::impostor) > 0 &&
           s.dropped_of(MessageKind::merge_result, DropReason::own_id) > 0 &&
           s.dropped_of(MessageKind::merge_result, DropReason::invalid) > 0 &&
           s.dropped_of(MessageKind::merge_result, DropReason::unknown_robot) > 0 &&
           s.dropped_of(MessageKind::descriptors, DropReason::impostor) > 0 &&
           s.dropped_of(MessageKind::descriptors, DropReason::wrong_dims) > 0 &&
           s.dropped_of(MessageKind::submap_chunk, DropReason::invalid) > 0 && s.sphere_radius_clamped > 0 &&
           s.sphere_requests_replaced + s.sphere_requests_coalesced > 0;
  }, 30.0);
  stop = true;
  flood.join();
  ASSERT_TRUE(merged) << "the honest pair merges under attack";

  for (int r = 0; r < 2; ++r) {
    const Pose gt = sim::ground_truth_between(pair.sim, r, 1 - r);
    const Pose T = from_pose12(pair.merged(r)->T_own_peer);
    EXPECT_LT(translation_error(gt, T), 0.10) << pair.id(r);
    EXPECT_LT(rotation_error_deg(gt, T), 0.5) << pair.id(r);
  }
  // Nothing forged is believed: no result about "ghost", none from "evil", B is not
  // "collided", and what A saw of B's results is B's own.
  ASSERT_TRUE(eventually([&] {
    for (const auto& m : pair.a->swarm_results())
      if (m.robot_id == B && m.peer_id == A && m.status == "merged") return true;
    return false;
  }, 10.0)) << "B's own result reaches A";
  for (const auto& m : pair.a->swarm_results()) {
    EXPECT_NE(m.peer_id, "ghost");
    EXPECT_NE(m.robot_id, "evil");
    if (m.robot_id == B && m.peer_id == A) {
      // What A holds as B's result is B's own, not the forged one 123 m off.
      const auto own = pair.merged(1);
      ASSERT_TRUE(own);
      EXPECT_LT(translation_error(from_pose12(own->T_own_peer), from_pose12(m.T_own_peer)), 1e-6);
    }
  }
  for (const auto& p : pair.a->peers()) {
    if (p.robot_id == B) {
      EXPECT_EQ(p.state, PeerState::Active) << p.reason;
    }
  }

  const DaemonStats s = pair.a->stats();
  EXPECT_GT(s.dropped_of(MessageKind::status, DropReason::impostor), 0u);
  EXPECT_GT(s.dropped_of(MessageKind::merge_result, DropReason::impostor), 0u);
  EXPECT_GT(s.dropped_of(MessageKind::merge_result, DropReason::own_id), 0u);
  EXPECT_GT(s.dropped_of(MessageKind::merge_result, DropReason::invalid), 0u);
  EXPECT_GT(s.dropped_of(MessageKind::merge_result, DropReason::unknown_robot), 0u);
  EXPECT_GT(s.dropped_of(MessageKind::descriptors, DropReason::impostor), 0u);
  EXPECT_GT(s.dropped_of(MessageKind::descriptors, DropReason::wrong_dims), 0u);
  EXPECT_GT(s.dropped_of(MessageKind::submap_chunk, DropReason::invalid), 0u);
  EXPECT_GT(s.sphere_radius_clamped, 0u);
  EXPECT_GT(s.sphere_requests_replaced + s.sphere_requests_coalesced, 0u) << "the flood was bounded";
  EXPECT_EQ(s.merge_faults, 0u) << "no merge failed on a malformed descriptor";
  EXPECT_EQ(s.transport_handler_faults, 0u);
  // "evil" sent descriptors of the wrong size only: it is never merged with.
  for (const auto& rec : pair.a->merge_log()) EXPECT_NE(rec.result.peer_id, "evil");
  pair.stop();
}

// A fake robot with plausible descriptors that never answers a sphere request: the merge
// with it gives up after one request, and the honest merge is not held up by it.
TEST_P(DaemonHostile, SilentFakeRobotCostsOneTimeout) {
  const std::string backend = GetParam();
  const int domain = next_domain(backend);
  HonestPair pair(domain, backend);
  Attacker fake(domain, backend);
  // The fake copies A's own descriptors (so every candidate looks perfect) under its id.
  pair.start_and_feed();
  ASSERT_TRUE(pair.a->wait_ingested(120.0));
  auto descriptors = make_descriptor_backend(MergeConfig{}.descriptor);
  const auto& rb = pair.sim.robots[0];
  const SensorInfo s = sensor_of(rb);
  std::vector<KeyframeDescriptor> kds;
  for (size_t k = 0; k < 120; ++k)
    kds.push_back({static_cast<int>(k), rb.poses[k], descriptors->compute(rb.scans[k].points, rb.poses[k], s)});
  transport::DescriptorBatch d = transport::encode_descriptor_batch(kds);
  d.robot_id = "fake";
  d.backend = descriptors->name();
  const auto t0 = std::chrono::steady_clock::now();
  fake.t->publish(d);
  auto st = status_as("fake", 7);
  st.keyframes = 120;
  fake.t->publish(st);

  ASSERT_TRUE(eventually([&] { return pair.merged(0) && pair.merged(1); }, 120.0));
  ASSERT_TRUE(eventually([&] {
    for (const auto& rec : pair.a->merge_log())
      if (rec.result.peer_id == "fake") return true;
    return false;
  }, 60.0));
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const auto& rec : pair.a->merge_log())
    if (rec.result.peer_id == "fake") {
      EXPECT_EQ(rec.result.status, "no_overlap");
      EXPECT_EQ(rec.sphere_requests, 1) << "a silent peer is asked once a merge, not once a candidate";
      EXPECT_EQ(rec.sphere_answered, 0);
      // One request: (1 + retries) x timeout = 2 s, plus the merge itself.
      EXPECT_LT(rec.latency_ms, 2.0 * 1000.0 + 10000.0);
      break;
    }
  std::printf("honest pair merged and the fake given up on within %.1f s\n", elapsed);
  pair.stop();
}

INSTANTIATE_TEST_SUITE_P(Backends, DaemonHostile, ::testing::Values("inproc", "cyclonedds", "fastdds"),
                         [](const ::testing::TestParamInfo<std::string>& i) { return i.param; });

// A robot restarted with kill -9: its old participant is silent but not reported gone, so
// its new participant is not believed until the old one's claim runs out (peer_timeout_s).
// What the new one said meanwhile (its transient-local descriptors, delivered once) is kept
// aside and used when it takes the id over: the restart loses nothing.
TEST(DaemonRestartedPeer, WhatItSaidBeforeTakingItsIdBackIsNotLost) {
  const int domain = next_domain("inproc");
  auto c = config_for("a", domain, "inproc");
  c.daemon.min_keyframes = 1000;  // no merge: the test is about what a holds of b
  Daemon a(c, transport::make_transport(c.transport));
  a.start();
  auto descriptors = make_descriptor_backend(MergeConfig{}.descriptor);
  auto batch_of = [&](int first, int n) {
    transport::DescriptorBatch d;
    d.robot_id = "b";
    d.backend = descriptors->name();
    d.batch = static_cast<uint32_t>(first);
    for (int k = first; k < first + n; ++k) {
      transport::KeyframeDescriptorMsg m;
      m.keyframe = k;
      m.rotation = {0.0f, 0.0f, 0.0f, 1.0f};
      m.q_offset = 0.5f;
      m.q_codes.assign(descriptors->q_size(), 0);
      d.keyframes.push_back(std::move(m));
    }
    return d;
  };
  auto keyframes_of_b = [&] {
    for (const auto& p : a.peers())
      if (p.robot_id == "b") return static_cast<int>(p.status_keyframes);
    return -1;
  };
  // The old b: heard, then silent (its process killed; its participant lingers).
  // Statuses claim no keyframes: what a reports of b is then the descriptors it holds.
  Attacker old_b(domain, "inproc");
  auto old_st = status_as("b", 1);
  old_st.keyframes = 0;
  old_b.t->publish(old_st);
  old_b.t->publish(batch_of(0, 5));
  ASSERT_TRUE(eventually([&] { return keyframes_of_b() == 5; }, 5.0));
  // The new b: a new instance, its restored 20 descriptors at once, then heartbeats.
  Attacker new_b(domain, "inproc");
  auto st = status_as("b", 2);
  st.keyframes = 0;
  new_b.t->publish(st);
  new_b.t->publish(batch_of(0, 10));
  new_b.t->publish(batch_of(10, 10));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(keyframes_of_b(), 5) << "while the old participant holds the id, the new one is not believed";
  EXPECT_GT(a.stats().dropped_of(MessageKind::descriptors, DropReason::impostor), 0u);
  ASSERT_TRUE(eventually([&] {
    new_b.t->publish(st);  // heartbeats, until the old claim runs out (peer_timeout_s 2 s)
    return keyframes_of_b() == 20;
  }, 10.0)) << "b's descriptors sent before it took its id back were lost: " << keyframes_of_b();
  a.stop();
}

// `frame peers` / `frame results` (SwarmView) listen to the bus too: a NaN result or a
// malformed status is not stored or shown, a valid one is.
TEST(SwarmViewHostile, InvalidMessagesAreNotStored) {
  const int domain = next_domain("inproc");
  transport::TransportConfig c;
  c.backend = "inproc";
  c.domain_id = domain;
  SwarmView view(c);
  view.start();
  Attacker evil(domain, "inproc");
  auto nan = result_as("robot1", "robot2");
  nan.rmse_m = std::numeric_limits<double>::quiet_NaN();
  evil.t->publish(nan);
  auto bad_status = status_as("robot 9", 1);  // a space is no robot-id character
  evil.t->publish(bad_status);
  evil.t->publish(result_as("robot3", "robot4"));
  ASSERT_TRUE(eventually([&] { return view.results().size() == 1; }, 5.0)) << "the valid result is shown";
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  ASSERT_EQ(view.results().size(), 1u);
  EXPECT_EQ(view.results()[0].robot_id, "robot3");
  EXPECT_EQ(view.robots().count("robot 9"), 0u);
  view.stop();
}
