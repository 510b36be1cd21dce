// The daemon's decisions, without threads or transport: peer compatibility, id collisions,
// restarts, liveness, merge triggers, result replacement and composition.
#include "daemon/peers.hpp"

#include <gtest/gtest.h>

using namespace frame;
using namespace frame::daemon;

namespace {

transport::Status status(const std::string& id, uint64_t instance, const std::string& version = FRAME_VERSION,
                         const std::string& backend = "fourier") {
  transport::Status s;
  s.robot_id = id;
  s.instance = instance;
  s.version = version;
  s.descriptor_backend = backend;
  return s;
}

transport::DescriptorBatch batch(const std::string& id, int first, int n, const std::string& backend = "fourier") {
  transport::DescriptorBatch b;
  b.robot_id = id;
  b.backend = backend;
  for (int k = first; k < first + n; ++k) {
    transport::KeyframeDescriptorMsg m;
    m.keyframe = k;
    m.rotation = {0.0f, 0.0f, 0.0f, 1.0f};
    m.q_step = 1.0f;
    m.q_codes = {1, 2};
    b.keyframes.push_back(m);
  }
  return b;
}

PeerTable table(PeerPolicy policy = {}) { return PeerTable("a", 1, FRAME_VERSION, "fourier", policy); }

// The bookkeeping of one merge attempt with `b` at time `at`, over these map sizes.
void attempted_once(PeerInfo* b, double at, int own_keyframes, int peer_keyframes) {
  b->merges = 1;
  b->last_attempt = at;
  b->merged_own_keyframes = own_keyframes;
  b->merged_peer_keyframes = peer_keyframes;
}

transport::MergeResultMsg result(const std::string& own, const std::string& peer, const Pose& T,
                                 const std::string& status = "merged") {
  transport::MergeResultMsg r;
  r.robot_id = own;
  r.peer_id = peer;
  r.status = status;
  r.T_own_peer = to_pose12(T);
  r.inlier_ratio = 0.8;
  r.rmse_m = 0.05;
  return r;
}

Pose pose(double yaw_deg, double x, double y) {
  Pose T = Pose::Identity();
  T.linear() = Rz(yaw_deg * M_PI / 180.0);
  T.translation() = Eigen::Vector3d(x, y, 0.3);
  return T;
}

}  // namespace

TEST(PeerTable, DiscoveryFromStatusOrDescriptors) {
  auto t = table();
  EXPECT_EQ(t.on_status(status("b", 7), 0.0).kind, PeerEventKind::discovered);
  EXPECT_EQ(t.on_descriptors(batch("c", 0, 3), 100, 0.0).kind, PeerEventKind::discovered);
  EXPECT_EQ(t.find("c")->descriptors.size(), 3u);
  EXPECT_EQ(t.find("c")->descriptor_bytes, 100u);
  // Duplicate batches (transient-local replays) do not duplicate keyframes.
  t.on_descriptors(batch("c", 0, 3), 100, 0.1);
  EXPECT_EQ(t.find("c")->descriptors.size(), 3u);
}

TEST(PeerTable, OwnIdCollisionIsReportedOnce) {
  auto t = table();
  EXPECT_EQ(t.on_status(status("a", 1), 0.0).kind, PeerEventKind::none) << "our own heartbeat is not a collision";
  EXPECT_EQ(t.on_status(status("a", 99), 0.0).kind, PeerEventKind::own_id_collision);
  EXPECT_TRUE(t.own_id_collision());
  EXPECT_EQ(t.on_status(status("a", 99), 1.0).kind, PeerEventKind::none);
  EXPECT_EQ(t.on_descriptors(batch("a", 0, 5), 10, 1.0).kind, PeerEventKind::none);
  EXPECT_EQ(t.find("a"), nullptr) << "messages carrying our id are never taken as a peer";
}

TEST(PeerTable, PeerIdCollisionVersusRestart) {
  auto t = table();
  t.on_status(status("b", 10), 0.0);
  t.on_descriptors(batch("b", 0, 6), 10, 0.0);
  // A new instance while the old one is silent: a restart, descriptors reset.
  EXPECT_EQ(t.on_status(status("b", 11), 1.0).kind, PeerEventKind::restarted);
  EXPECT_EQ(t.find("b")->descriptors.size(), 0u);
  EXPECT_EQ(t.find("b")->state, PeerState::Active);
  // The old instance speaks again: two processes share the id.
  EXPECT_EQ(t.on_status(status("b", 10), 1.5).kind, PeerEventKind::id_collision);
  EXPECT_EQ(t.find("b")->state, PeerState::Collided);
  EXPECT_TRUE(t.due_merges(100, 2.0).empty());
  // Only one instance heard for longer than the timeout: one robot again.
  EXPECT_EQ(t.on_status(status("b", 10), 30.0).kind, PeerEventKind::id_collision_resolved);
  EXPECT_EQ(t.find("b")->state, PeerState::Active);
}

TEST(PeerTable, IncompatibleVersionAndBackend) {
  auto t = table();
  EXPECT_EQ(t.on_status(status("b", 2, "99.0.0"), 0.0).kind, PeerEventKind::incompatible_version);
  EXPECT_EQ(t.find("b")->state, PeerState::Incompatible);
  EXPECT_EQ(t.on_descriptors(batch("c", 0, 6, "oreos"), 10, 0.0).kind, PeerEventKind::incompatible_backend);
  EXPECT_EQ(t.find("c")->state, PeerState::Incompatible);
  EXPECT_TRUE(t.find("c")->descriptors.empty());
  EXPECT_TRUE(t.due_merges(100, 1.0).empty());
  EXPECT_EQ(version_major("1.2.3"), 1);
  EXPECT_EQ(version_major("x"), -1);
}

TEST(PeerTable, LostAndBack) {
  PeerPolicy p;
  p.peer_timeout_s = 5.0;
  auto t = table(p);
  t.on_status(status("b", 3), 0.0);
  EXPECT_TRUE(t.check_liveness(4.0).empty());
  const auto lost = t.check_liveness(6.0);
  ASSERT_EQ(lost.size(), 1u);
  EXPECT_EQ(lost[0].kind, PeerEventKind::lost);
  EXPECT_EQ(t.find("b")->state, PeerState::Lost);
  EXPECT_EQ(t.on_status(status("b", 3), 7.0).kind, PeerEventKind::back);
  EXPECT_EQ(t.find("b")->state, PeerState::Active);
}

TEST(PeerTable, MergeTriggers) {
  PeerPolicy p;
  p.min_keyframes = 5;
  p.remerge_growth = 0.5;
  auto t = table(p);
  t.on_descriptors(batch("b", 0, 4), 10, 0.0);
  EXPECT_TRUE(t.due_merges(10, 0.0).empty()) << "the peer has fewer than min_keyframes";
  t.on_descriptors(batch("b", 4, 2), 10, 0.0);
  EXPECT_TRUE(t.due_merges(4, 0.0).empty()) << "we have fewer than min_keyframes";
  auto due = t.due_merges(10, 1.0);
  ASSERT_EQ(due.size(), 1u);
  PeerInfo* b = t.find("b");
  EXPECT_EQ(b->trigger, "discovery");
  // The daemon runs it.
  b->in_flight = true;
  EXPECT_TRUE(t.due_merges(10, 1.0).empty()) << "one merge at a time per peer";
  b->in_flight = false;
  attempted_once(b, 2.0, 10, 6);
  b->trigger.clear();
  EXPECT_TRUE(t.due_merges(14, 3.0).empty()) << "grown by less than 50 %";
  due = t.due_merges(15, 3.0);
  ASSERT_EQ(due.size(), 1u);
  EXPECT_EQ(b->trigger, "growth");
  b->trigger.clear();
  t.on_descriptors(batch("b", 6, 3), 10, 3.0);
  EXPECT_EQ(t.due_merges(10, 3.0).size(), 1u) << "the peer's map grew to 9 >= 1.5 * 6";
}

TEST(PeerTable, FinalMapsAreRefreshedWithoutAMerge) {
  PeerPolicy p;
  p.remerge_growth = 0.5;
  p.refresh_s = 10.0;
  auto t = table(p);
  t.on_descriptors(batch("b", 0, 12), 10, 0.0);
  PeerInfo* b = t.find("b");
  attempted_once(b, 0.0, 10, 10);
  EXPECT_TRUE(t.due_merges(11, 5.0).empty());
  EXPECT_EQ(t.due_merges(11, 11.0).size(), 1u) << "grew a little, no merge yet, 10 s passed";
  EXPECT_EQ(b->trigger, "refresh");
  b->trigger.clear();
  b->has_merged = true;
  EXPECT_TRUE(t.due_merges(11, 12.0).empty()) << "with a merged result only real growth re-merges";
  b->has_merged = false;
  b->merged_own_keyframes = 11;
  b->merged_peer_keyframes = 12;
  EXPECT_TRUE(t.due_merges(11, 30.0).empty()) << "nothing new: no refresh";
}

TEST(PeerTable, UnansweredMergeIsRetried) {
  PeerPolicy p;
  p.retry_unanswered_s = 10.0;
  auto t = table(p);
  t.on_descriptors(batch("b", 0, 10), 10, 0.0);
  PeerInfo* b = t.find("b");
  attempted_once(b, 0.0, 10, 10);
  b->last_attempt_unanswered = true;
  EXPECT_TRUE(t.due_merges(10, 5.0).empty());
  EXPECT_EQ(t.due_merges(10, 11.0).size(), 1u);
  EXPECT_EQ(b->trigger, "retry");
}

TEST(Results, OnlyABetterResultReplaces) {
  auto good = result("a", "b", pose(10, 1, 2));
  auto worse = good;
  worse.inlier_ratio = 0.6;
  worse.rmse_m = 0.12;
  auto none = result("a", "b", Pose::Identity(), "no_overlap");
  auto composed = result("a", "b", pose(10, 1, 2), "composed");
  EXPECT_TRUE(better_result(good, nullptr, 0.25));
  EXPECT_FALSE(better_result(worse, &good, 0.25));
  EXPECT_TRUE(better_result(good, &worse, 0.25));
  EXPECT_FALSE(better_result(none, &good, 0.25)) << "no overlap never hides a merge";
  EXPECT_TRUE(better_result(none, &none, 0.25));
  EXPECT_TRUE(better_result(good, &composed, 0.25)) << "a direct merge beats a composed one";
  EXPECT_FALSE(better_result(composed, &worse, 0.25));
  EXPECT_TRUE(better_result(composed, &none, 0.25));
}

TEST(Results, ComposeThroughAThirdRobot) {
  const Pose T_ab = pose(30, 5, -2), T_bc = pose(-70, 12, 4), T_cd = pose(5, 1, 1);
  ResultGraph g;
  g.add(result("a", "b", T_ab));
  // c's result with b (the reverse direction) is used inverted.
  g.add(result("c", "b", T_bc.inverse()));
  EXPECT_FALSE(g.compose("a", "b", 0.0)) << "a's own result is not a composition";
  auto ba = g.compose("b", "a", 0.0);
  ASSERT_TRUE(ba) << "b adopts a's result about it, inverted";
  EXPECT_EQ(ba->via, "a");
  EXPECT_LT(translation_error(T_ab.inverse(), from_pose12(ba->T_own_peer)), 1e-9);
  auto ac = g.compose("a", "c", 5.0);
  ASSERT_TRUE(ac);
  EXPECT_EQ(ac->status, "composed");
  EXPECT_EQ(ac->via, "b");
  const Pose T = from_pose12(ac->T_own_peer);
  EXPECT_LT(translation_error(T_ab * T_bc, T), 1e-9);
  EXPECT_LT(rotation_error_deg(T_ab * T_bc, T), 1e-9);
  // Two hops.
  g.add(result("c", "d", T_cd));
  auto ad = g.compose("a", "d", 5.0);
  ASSERT_TRUE(ad);
  EXPECT_EQ(ad->via, "b,c");
  EXPECT_LT(translation_error(T_ab * T_bc * T_cd, from_pose12(ad->T_own_peer)), 1e-9);
  // No path; composed and no_overlap results are not edges.
  g.add(result("e", "f", pose(0, 1, 1), "no_overlap"));
  EXPECT_FALSE(g.compose("a", "f", 0.0));
  EXPECT_FALSE(g.compose("a", "zz", 0.0));
}

TEST(Results, Pose12RoundTrip) {
  const Pose T = pose(123, -4, 8);
  EXPECT_LT(translation_error(T, from_pose12(to_pose12(T))), 1e-12);
  EXPECT_LT(rotation_error_deg(T, from_pose12(to_pose12(T))), 1e-9);
}

TEST(PeerTable, FirstMergesGoBeforeRemerges) {
  PeerPolicy p;
  p.min_keyframes = 5;
  p.remerge_growth = 0.5;
  auto t = table(p);
  t.on_descriptors(batch("b", 0, 10), 10, 0.0);
  PeerInfo* b = t.find("b");
  attempted_once(b, 0.0, 10, 10);
  b->has_merged = true;
  t.on_descriptors(batch("c", 0, 10), 10, 1.0);
  // b grew by 50 % (a remerge), c was never merged with: only c's first merge starts.
  t.on_descriptors(batch("b", 10, 5), 10, 1.0);
  auto due = t.due_merges(10, 2.0);
  ASSERT_EQ(due.size(), 1u);
  EXPECT_EQ(due[0], "c");
  PeerInfo* c = t.find("c");
  c->in_flight = true;
  EXPECT_TRUE(t.due_merges(10, 2.5).empty()) << "b's remerge started beside c's first merge";
  EXPECT_EQ(b->trigger, "growth") << "b's trigger stands while it waits";
  EXPECT_DOUBLE_EQ(b->trigger_time, 2.0);
  // c's merge ends without a merged result: b's remerge is due, c is not (nothing grew).
  c->in_flight = false;
  c->merges = 1;
  c->last_attempt = 3.0;
  c->merged_own_keyframes = 10;
  c->merged_peer_keyframes = 10;
  c->trigger.clear();
  due = t.due_merges(10, 3.0);
  ASSERT_EQ(due.size(), 1u);
  EXPECT_EQ(due[0], "b");
  EXPECT_DOUBLE_EQ(b->trigger_time, 2.0) << "its latency counts the wait";
}
