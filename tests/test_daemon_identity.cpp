// Who speaks for which robot (IdentityTable) and how sphere requests wait (SphereRequestQueue):
// the pure decisions behind the daemon's defences against forged and flooding peers.
#include "daemon/identity.hpp"
#include "daemon/sphere_queue.hpp"

#include <gtest/gtest.h>

using namespace frame::daemon;

TEST(IdentityTable, FirstSpeakerHoldsTheIdAndOthersAreImpostors) {
  IdentityTable t("a", {});
  EXPECT_EQ(t.claim("b", "P1", 0.0), Claim::accepted);
  EXPECT_EQ(t.claim("b", "P1", 0.5), Claim::accepted);
  EXPECT_EQ(t.claim("b", "P2", 1.0), Claim::impostor) << "a second participant cannot speak as b";
  EXPECT_TRUE(t.speaks_for("b", "P1"));
  EXPECT_FALSE(t.speaks_for("b", "P2"));
  EXPECT_FALSE(t.speaks_for("c", "P1")) << "no binding is made by asking";
  EXPECT_EQ(t.holder("b"), "P1");
}

TEST(IdentityTable, OwnIdIsNeverBelieved) {
  IdentityTable t("a", {});
  EXPECT_EQ(t.claim("a", "P1", 0.0), Claim::own_id);
  EXPECT_FALSE(t.speaks_for("a", "P1"));
}

TEST(IdentityTable, AllowListDropsStrangers) {
  IdentityPolicy p;
  p.swarm = {"a", "b"};
  IdentityTable t("a", p);
  EXPECT_EQ(t.claim("b", "P1", 0.0), Claim::accepted);
  EXPECT_EQ(t.claim("mallory", "P2", 0.0), Claim::not_in_swarm);
  EXPECT_TRUE(t.in_swarm("b"));
  EXPECT_FALSE(t.in_swarm("mallory"));
  IdentityTable open("a", {});
  EXPECT_TRUE(open.in_swarm("anyone"));
}

TEST(IdentityTable, ARestartedRobotTakesItsIdBack) {
  IdentityPolicy p;
  p.release_after_s = 3.0;
  IdentityTable t("a", p);
  ASSERT_EQ(t.claim("b", "OLD", 0.0), Claim::accepted);
  // The old process is silent (killed) but DDS has not reported it gone yet.
  EXPECT_EQ(t.claim("b", "NEW", 2.0), Claim::impostor) << "within release_after_s the holder keeps the id";
  EXPECT_EQ(t.claim("b", "NEW", 3.5), Claim::accepted) << "a holder silent for release_after_s gives it up";
  EXPECT_EQ(t.claim("b", "OLD", 4.0), Claim::impostor);
  // A participant that leaves frees its ids at once.
  t.participant_left("NEW");
  EXPECT_EQ(t.holder("b"), "");
  EXPECT_EQ(t.claim("b", "OTHER", 4.1), Claim::accepted);
}

namespace {
frame::transport::SubmapRequest req(const std::string& who, uint32_t id, int keyframe, float radius = 10.0f) {
  frame::transport::SubmapRequest r;
  r.requester = who;
  r.responder = "a";
  r.request_id = id;
  r.keyframe = keyframe;
  r.radius = radius;
  return r;
}
}  // namespace

TEST(SphereRequestQueue, RequestersAreServedInTurn) {
  SphereRequestQueue q;
  // A flooding requester queues first, an honest one after it.
  for (int k = 0; k < 4; ++k) EXPECT_EQ(q.push(req("flood", 100 + k, k)), Enqueue::queued);
  EXPECT_EQ(q.push(req("honest", 1, 7)), Enqueue::queued);
  std::vector<std::string> order;
  while (auto r = q.pop()) order.push_back(r->requester);
  ASSERT_EQ(order.size(), 5u);
  // The honest request is served within the first two, not after the whole flood.
  EXPECT_TRUE(order[0] == "honest" || order[1] == "honest");
  EXPECT_TRUE(q.empty());
}

TEST(SphereRequestQueue, FullQueueDropsItsOldestAndIdenticalRequestsCoalesce) {
  SphereQueuePolicy p;
  p.max_per_requester = 2;
  SphereRequestQueue q(p);
  EXPECT_EQ(q.push(req("x", 1, 1)), Enqueue::queued);
  EXPECT_EQ(q.push(req("x", 2, 2)), Enqueue::queued);
  EXPECT_EQ(q.push(req("x", 3, 2)), Enqueue::coalesced) << "same sphere: one cut, the newest id";
  EXPECT_EQ(q.size(), 2u);
  EXPECT_EQ(q.push(req("x", 4, 3)), Enqueue::replaced_oldest);
  EXPECT_EQ(q.size(), 2u) << "bounded per requester";
  auto a = q.pop();
  auto b = q.pop();
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->request_id, 3u) << "keyframe 2, under the id the requester waits on";
  EXPECT_EQ(b->request_id, 4u);
  EXPECT_FALSE(q.pop());
}

TEST(SphereRequestQueue, TooManyRequestersAreRefused) {
  SphereQueuePolicy p;
  p.max_requesters = 3;
  SphereRequestQueue q(p);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(q.push(req("r" + std::to_string(i), i, 0)), Enqueue::queued);
  EXPECT_EQ(q.push(req("r9", 9, 0)), Enqueue::refused);
  EXPECT_EQ(q.push(req("r1", 10, 5)), Enqueue::queued) << "a requester already queued still queues";
}

TEST(IdentityTable, AnUnknownWriterBindsNothing) {
  IdentityTable t("a", {});
  EXPECT_EQ(t.claim("b", "", 0.0), Claim::accepted) << "a free id is heard";
  EXPECT_EQ(t.holder("b"), "") << "but not bound to nobody";
  EXPECT_EQ(t.claim("b", "P1", 0.1), Claim::accepted);
  EXPECT_EQ(t.claim("b", "", 0.2), Claim::impostor) << "a held id is not spoken for by an unknown writer";
}
