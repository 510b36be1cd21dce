// The in-process bus: every message type, transient-local history, on_participant.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>

#include "test_transport_common.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/submap_codec.hpp"

using namespace frame::test;

namespace {

TransportConfig inproc_config(int domain) {
  TransportConfig c;
  c.backend = "inproc";
  c.domain_id = domain;
  return c;
}

}  // namespace

// The DDS tests' domains (test_domain.hpp): one per key in a process, and a domain one live
// process holds cannot be taken by another, so ctest's parallel processes never meet.
TEST(TestDomain, ADomainHeldByOneProcessIsRefusedToAnother) {
  const int mine = test_domain(5);
  EXPECT_EQ(test_domain(5), mine) << "the same key, the same domain";
  EXPECT_NE(test_domain(6), mine) << "another key, another domain";
  EXPECT_GE(mine, kFirstTestDomain);
  EXPECT_LE(mine, kLastTestDomain);
  const std::string file = (std::filesystem::temp_directory_path() / "frame-test-domains" / std::to_string(mine)).string();
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // Another process: only system calls here (the parent may have threads).
    const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    _exit(fd >= 0 && ::flock(fd, LOCK_EX | LOCK_NB) != 0 ? 0 : 1);
  }
  int st = 0;
  ASSERT_EQ(waitpid(child, &st, 0), child);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0) << "another process could take domain " << mine;
}

TEST(TransportInproc, UnknownBackendThrows) {
  TransportConfig c;
  c.backend = "zeromq";
  try {
    make_transport(c);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("zeromq"), std::string::npos);
  }
}

TEST(TransportInproc, EveryMessageTypeArrives) {
  Collector ca, cb;
  const int domain = test_domain();
  auto a = make_transport(inproc_config(domain));
  auto bc = inproc_config(domain);
  bc.subscribe_keyframes = true;
  auto b = make_transport(bc);
  EXPECT_EQ(a->backend(), "inproc");
  a->start(ca.handlers());
  b->start(cb.handlers());

  const auto batch = sample_batch("robot-a", 3, 200);
  const auto status = sample_status("robot-a");
  const auto request = sample_request("robot-a", 11);
  frame::Cloud cloud;
  for (int i = 0; i < 40000; ++i)
    cloud.emplace_back(0.0005f * i, std::sin(0.01f * i), std::cos(0.01f * i));
  auto chunks = encode_submap(cloud, Eigen::Vector3d(1, 2, 3), 30.f, request, 16384);
  ASSERT_GE(chunks.size(), 2u);
  frame::transport::attach_w(chunks.front(), std::vector<float>(240, 0.375f));  // w rides on chunk 0
  chunks.front().w_codes[17] = 201;
  const auto merge = sample_merge("robot-a", "robot-b");
  const auto kf = sample_keyframe("robot-a", 5000);

  a->publish(batch);
  a->publish(status);
  a->publish(request);
  for (const auto& c : chunks) a->publish(c);
  a->publish(merge);
  a->publish(kf);

  ASSERT_TRUE(cb.wait([&] {
    return cb.descriptors.size() == 1 && cb.status.size() == 1 && cb.requests.size() == 1 &&
           cb.chunks.size() == chunks.size() && cb.merges.size() == 1 && cb.keyframes.size() == 1;
  }));
  std::lock_guard<std::mutex> l(cb.m);
  EXPECT_EQ(first_difference(cb.descriptors[0], batch), "");
  EXPECT_EQ(first_difference(cb.status[0], status), "");
  EXPECT_EQ(first_difference(cb.requests[0], request), "");
  for (std::size_t i = 0; i < chunks.size(); ++i) EXPECT_EQ(first_difference(cb.chunks[i], chunks[i]), "") << i;
  EXPECT_EQ(first_difference(cb.merges[0], merge), "");
  EXPECT_EQ(first_difference(cb.keyframes[0], kf), "");
  // Every message names its publisher, as on_participant did.
  ASSERT_EQ(cb.participants.size(), 1u);
  const std::string a_id = cb.participants.begin()->first;
  EXPECT_EQ(a_id.rfind("inproc:" + std::to_string(domain) + ":", 0), 0u) << a_id;
  ASSERT_EQ(cb.origins.size(), 5u + chunks.size());
  for (const auto& o : cb.origins) EXPECT_EQ(o.participant, a_id);
  // No self-delivery; a does not subscribe to keyframes either.
  std::lock_guard<std::mutex> la(ca.m);
  EXPECT_TRUE(ca.descriptors.empty());
  EXPECT_TRUE(ca.keyframes.empty());
}

TEST(TransportInproc, KeyframesOnlyToSubscribers) {
  Collector ca, cb;
  const int domain = test_domain(1);
  auto a = make_transport(inproc_config(domain));
  auto b = make_transport(inproc_config(domain));  // subscribe_keyframes = false
  a->start(ca.handlers());
  b->start(cb.handlers());
  a->publish(sample_keyframe("robot-a", 10));
  a->publish(sample_status("robot-a"));
  ASSERT_TRUE(cb.wait([&] { return cb.status.size() == 1; }));
  std::lock_guard<std::mutex> l(cb.m);
  EXPECT_TRUE(cb.keyframes.empty());
}

TEST(TransportInproc, LateJoinerGetsTransientLocalHistory) {
  Collector ca;
  Collector cb;
  const int domain = test_domain(2);
  auto wc = inproc_config(domain);
  wc.history_depth = 2;
  auto a = make_transport(wc);
  a->start(ca.handlers());
  for (uint32_t b = 0; b < 5; ++b) a->publish(sample_batch("robot-a", b, 3));
  // Same key (robot-a, 4) three more times: keep-last 2 of that instance survive.
  auto again = sample_batch("robot-a", 4, 1);
  a->publish(again);
  a->publish(again);
  a->publish(sample_merge("robot-a", "robot-b"));
  auto newer = sample_merge("robot-a", "robot-b");
  newer.fitness = 0.99;
  a->publish(newer);                                  // replaces the older one (same pair)
  a->publish(sample_merge("robot-a", "robot-c"));
  a->publish(sample_status("robot-a"));               // volatile: not replayed
  a->publish(sample_request("robot-a", 1));           // volatile: not replayed

  auto b = make_transport(inproc_config(domain));
  b->start(cb.handlers());
  ASSERT_TRUE(cb.wait([&] { return cb.descriptors.size() == 6 && cb.merges.size() == 2; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::lock_guard<std::mutex> l(cb.m);
  ASSERT_EQ(cb.descriptors.size(), 6u);  // batches 0..3, and two samples of batch 4
  for (uint32_t i = 0; i < 4; ++i) EXPECT_TRUE(same(cb.descriptors[i], sample_batch("robot-a", i, 3)));
  EXPECT_TRUE(same(cb.descriptors[4], again));
  EXPECT_TRUE(same(cb.descriptors[5], again));
  ASSERT_EQ(cb.merges.size(), 2u);
  EXPECT_TRUE(same(cb.merges[0], newer));
  EXPECT_EQ(cb.merges[1].peer_id, "robot-c");
  EXPECT_TRUE(cb.status.empty());
  EXPECT_TRUE(cb.requests.empty());
}

TEST(TransportInproc, ParticipantDiscoveryAndLeave) {
  Collector ca, cb;
  const int domain = test_domain(3);
  auto a = make_transport(inproc_config(domain));
  a->start(ca.handlers());
  {
    auto b = make_transport(inproc_config(domain));
    b->start(cb.handlers());
    ASSERT_TRUE(ca.wait([&] { return ca.alive_participants() == 1; }));
    ASSERT_TRUE(cb.wait([&] { return cb.alive_participants() == 1; }));
    std::lock_guard<std::mutex> l(ca.m);
    std::lock_guard<std::mutex> l2(cb.m);
    // Each sees the other, not itself.
    EXPECT_NE(ca.participants.begin()->first, cb.participants.begin()->first);
  }  // b destroyed: a sees it leave
  ASSERT_TRUE(ca.wait([&] { return ca.alive_participants() == 0 && ca.participant_events.size() == 2; }));
}

TEST(TransportInproc, DomainsAreSeparate) {
  Collector ca, cb;
  auto a = make_transport(inproc_config(test_domain(4)));
  auto b = make_transport(inproc_config(test_domain(5)));
  a->start(ca.handlers());
  b->start(cb.handlers());
  a->publish(sample_status("robot-a"));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::lock_guard<std::mutex> l(cb.m);
  EXPECT_TRUE(cb.status.empty());
  EXPECT_TRUE(cb.participants.empty());
}

TEST(TransportInproc, HandlersMayPublishFromCallbacks) {
  Collector ca;
  // Request -> reply from inside the handler (no deadlock: delivery is asynchronous).
  const int domain = test_domain(6);
  auto a = make_transport(inproc_config(domain));
  auto b = make_transport(inproc_config(domain));
  a->start(ca.handlers());
  Handlers hb;
  Transport* bp = b.get();
  hb.on_submap_request = [bp](const SubmapRequest& r, const Origin&) {
    frame::Cloud cloud{{1.f, 2.f, 3.f}};
    for (const auto& c : encode_submap(cloud, Eigen::Vector3d(1, 2, 3), r.radius, r)) bp->publish(c);
  };
  b->start(hb);
  a->publish(sample_request("robot-a", 5));
  ASSERT_TRUE(ca.wait([&] { return ca.chunks.size() == 1; }));
  std::lock_guard<std::mutex> l(ca.m);
  EXPECT_EQ(ca.chunks[0].request_id, 5u);
  EXPECT_EQ(ca.chunks[0].total_points, 1u);
}

// publish() before start() and after stop() neither throws nor reaches anyone, and what was
// published before start() is not kept for late joiners either. A publication while started
// is the control: the listener does hear that one.
TEST(TransportInproc, PublishBeforeStartAndAfterStopIsNoop) {
  const int domain = test_domain(7);
  Collector cl, ca, cj;
  auto listener = make_transport(inproc_config(domain));
  listener->start(cl.handlers());
  auto a = make_transport(inproc_config(domain));
  EXPECT_NO_THROW(a->publish(sample_status("before")));
  EXPECT_NO_THROW(a->publish(sample_batch("before", 1, 2)));
  EXPECT_NO_THROW(a->publish(sample_merge("before", "peer")));

  a->start(ca.handlers());
  a->publish(sample_status("during"));
  ASSERT_TRUE(cl.wait([&] { return cl.status.size() == 1; })) << "the control did not arrive";
  // A late joiner gets a's transient-local history: there is none.
  auto joiner = make_transport(inproc_config(domain));
  joiner->start(cj.handlers());
  ASSERT_TRUE(cj.wait([&] { return cj.alive_participants() == 2; }));

  a->stop();
  EXPECT_NO_THROW(a->publish(sample_status("after")));
  EXPECT_NO_THROW(a->publish(sample_batch("after", 2, 2)));
  EXPECT_NO_THROW(a->publish(sample_merge("after", "peer")));
  EXPECT_NO_THROW(a->stop());
  // Delivery is asynchronous: leave time for a wrong delivery to show, and a sample that
  // follows on the same path proves the earlier ones were not merely late.
  auto late = make_transport(inproc_config(domain));
  late->start(Handlers{});
  late->publish(sample_status("marker"));
  ASSERT_TRUE(cl.wait([&] { return cl.status.size() == 2; }));
  ASSERT_TRUE(cj.wait([&] { return cj.status.size() == 1; }));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));

  std::lock_guard<std::mutex> l(cl.m);
  std::lock_guard<std::mutex> lj(cj.m);
  std::lock_guard<std::mutex> la(ca.m);
  ASSERT_EQ(cl.status.size(), 2u);
  EXPECT_EQ(cl.status[0].robot_id, "during");
  EXPECT_EQ(cl.status[1].robot_id, "marker");
  EXPECT_TRUE(cl.descriptors.empty());
  EXPECT_TRUE(cl.merges.empty());
  ASSERT_EQ(cj.status.size(), 1u);
  EXPECT_EQ(cj.status[0].robot_id, "marker");
  EXPECT_TRUE(cj.descriptors.empty()) << "a pre-start batch was kept for late joiners";
  EXPECT_TRUE(cj.merges.empty()) << "a pre-start result was kept for late joiners";
  EXPECT_TRUE(ca.status.empty() && ca.descriptors.empty() && ca.merges.empty()) << "a heard itself";
}
