// The daemon's decisions, without threads or transport: peer compatibility, id collisions,
// restarts, liveness, merge triggers, result replacement and composition.
#include "daemon/peers.hpp"

#include <gtest/gtest.h>

#include <algorithm>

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

// Two peers due at once, b started by a worker and c queued behind it (in_flight, not
// started), c's retrieval distance half of b's.
PeerTable two_first_merges(PeerPolicy p) {
  auto t = table(p);
  t.on_descriptors(batch("b", 0, 10), 10, 0.0);
  t.on_descriptors(batch("c", 0, 10), 10, 0.0);
  for (const auto& id : t.due_merges(10, 0.0)) t.find(id)->in_flight = true;
  t.find("b")->retrieval_distance = 0.4f;
  t.find("c")->retrieval_distance = 0.2f;
  t.attempt_started("b", 0.0);
  EXPECT_FLOAT_EQ(t.find("b")->attempt_distance, 0.4f) << "the chance of the maps it starts with";
  return t;
}

PeerPolicy give_up_policy() {
  PeerPolicy p;
  p.min_keyframes = 5;
  p.remerge_growth = 0.5;
  p.give_up_after_s = 1.0;
  p.max_give_ups = 4;
  p.give_up_distance_ratio = 0.9;
  return p;
}

TEST(PeerTable, WorkersTakeFirstMergesLikeliestFirst) {
  auto t = table();
  for (const char* id : {"b", "c", "d", "e"}) t.on_descriptors(batch(id, 0, 10), 10, 0.0);
  t.find("b")->retrieval_distance = 0.5f;
  t.find("c")->retrieval_distance = -1.0f;  // not scored
  t.find("d")->retrieval_distance = 0.2f;
  t.find("e")->retrieval_distance = 0.1f;
  t.find("e")->has_merged = true;           // a remerge, however alike
  EXPECT_EQ(t.next_merge({"b", "c", "d", "e"}), "d") << "the smallest distance of the first merges";
  EXPECT_EQ(t.next_merge({"b", "c", "e"}), "b") << "scored before unscored";
  EXPECT_EQ(t.next_merge({"c", "e"}), "c") << "a first merge before a remerge";
  EXPECT_EQ(t.next_merge({"e"}), "e");
  t.find("b")->retrieval_distance = -1.0f;
  EXPECT_EQ(t.next_merge({"c", "b"}), "c") << "unscored: queue order";
  EXPECT_EQ(t.next_merge({}), "");
  EXPECT_EQ(t.next_merge({"unknown"}), "") << "an id the table does not know is never picked";
  EXPECT_EQ(t.next_merge({"unknown", "e"}), "e");
}

TEST(PeerTable, AFirstMergeIsGivenUpOnlyForAClearlyLikelierAttempt) {
  auto t = two_first_merges(give_up_policy());
  PeerInfo* b = t.find("b");
  PeerInfo* c = t.find("c");
  EXPECT_FALSE(t.should_give_up("b", 0.9)) << "within its budget";
  EXPECT_TRUE(t.should_give_up("b", 1.0)) << "c waits with half b's distance, budget spent";
  EXPECT_FALSE(t.should_give_up("c", 5.0)) << "a queued attempt is not running";
  c->retrieval_distance = 0.36f;
  EXPECT_FALSE(t.should_give_up("b", 5.0)) << "0.36 is 90 % of 0.4 but only 0.04 smaller";
  c->retrieval_distance = -1.0f;
  EXPECT_FALSE(t.should_give_up("b", 5.0)) << "an unscored peer takes no worker";

  // The same peer, rescored against the grown own map: a fresher attempt is likelier.
  b->retrieval_distance = 0.01f;
  EXPECT_TRUE(t.should_give_up("b", 5.0)) << "its own maps now overlap clearly better";
  b->retrieval_distance = 0.38f;
  EXPECT_FALSE(t.should_give_up("b", 5.0)) << "no clear gain";

  // The ratio bounds large distances: 0.93 is 0.07 smaller than 1.0, but 93 %.
  auto r = two_first_merges(give_up_policy());
  r.find("b")->attempt_distance = r.find("b")->retrieval_distance = 1.0f;
  r.find("c")->retrieval_distance = 0.93f;
  EXPECT_FALSE(r.should_give_up("b", 5.0));
  r.find("c")->retrieval_distance = 0.85f;
  EXPECT_TRUE(r.should_give_up("b", 5.0));

  // Nobody waits: c's attempt started too.
  c->retrieval_distance = 0.2f;
  t.attempt_started("c", 0.5);
  EXPECT_FALSE(t.should_give_up("b", 2.0)) << "a worker is given back only to a waiting first merge";

  // A peer with a merged result waiting does not count, and a remerge is never given up.
  auto u = two_first_merges(give_up_policy());
  u.find("c")->has_merged = true;
  EXPECT_FALSE(u.should_give_up("b", 2.0)) << "c's remerge waits for first merges anyway";
  u.find("c")->has_merged = false;
  u.find("b")->has_merged = true;
  u.find("b")->retrieval_distance = 0.01f;
  EXPECT_FALSE(u.should_give_up("b", 2.0)) << "a peer with a T12: its remerge runs to its end";
}

TEST(PeerTable, AGivenUpMergeIsNoAttemptAndIsDueAgainBehindTheWaiting) {
  auto t = two_first_merges(give_up_policy());
  t.on_descriptors(batch("d", 0, 10), 10, 0.5);
  ASSERT_TRUE(t.should_give_up("b", 1.0));
  t.attempt_given_up("b", 1.0);
  PeerInfo* b = t.find("b");
  EXPECT_FALSE(b->in_flight);
  EXPECT_EQ(b->merges, 0) << "not an attempt: nothing recorded, never a no_overlap";
  EXPECT_DOUBLE_EQ(b->last_attempt, -1.0);
  EXPECT_EQ(b->trigger, "discovery") << "its trigger stands";
  EXPECT_DOUBLE_EQ(b->trigger_time, 0.0) << "its latency counts from the first trigger";
  const auto due = t.due_merges(15, 1.0);
  ASSERT_EQ(due.size(), 2u) << "b is due again at once (c is still queued)";
  EXPECT_EQ(due[0], "d") << "d waited since before b was given up";
  EXPECT_EQ(due[1], "b");
  // A finished attempt resets the give-ups.
  b->in_flight = true;
  t.attempt_started("b", 1.5);
  t.attempt_finished("b", 15, 10, false, 2.5);
  EXPECT_EQ(b->merges, 1);
  EXPECT_EQ(b->given_up, 0);
  EXPECT_TRUE(b->trigger.empty());
  EXPECT_FALSE(b->in_flight);
}

TEST(PeerTable, GiveUpsAreBoundedSoAMergeThatWouldSucceedEndsAtLast) {
  const PeerPolicy p = give_up_policy();
  auto t = two_first_merges(p);
  // A likelier peer always waiting: the worst case for b.
  double now = 0.0, budget = p.give_up_after_s;
  int given_up = 0;
  for (int attempt = 0; attempt < 20; ++attempt) {
    EXPECT_FALSE(t.should_give_up("b", now + 0.99 * budget)) << "attempt " << attempt << ": within its budget";
    now += budget;
    if (!t.should_give_up("b", now)) break;
    t.attempt_given_up("b", now);
    ++given_up;
    budget *= 2.0;  // the next one's budget doubles
    t.find("b")->in_flight = true;
    t.attempt_started("b", now);
  }
  EXPECT_EQ(given_up, p.max_give_ups);
  EXPECT_FALSE(t.should_give_up("b", now + 1e6)) << "the last attempt runs to its end";
}

TEST(PeerTable, RetrievalScoringQueriesABoundedSample) {
  EXPECT_EQ(retrieval_queries(3, 8), (std::vector<size_t>{0, 1, 2})) << "small maps: every keyframe";
  const auto q = retrieval_queries(10000, 256);
  ASSERT_EQ(q.size(), 256u);
  EXPECT_TRUE(std::is_sorted(q.begin(), q.end()));
  EXPECT_EQ(std::adjacent_find(q.begin(), q.end()), q.end()) << "no keyframe twice";
  EXPECT_EQ(q.front(), 0u) << "the oldest part is sampled too";
  EXPECT_EQ(q.back(), 9999u);
  EXPECT_EQ(q[128], 10000u - 128u) << "the newest 128 all";
  EXPECT_LT(q[127], 10000u - 128u);
  EXPECT_GT(q[127], 9000u) << "the older ones spread to the newest";
}
