// Fast DDS and Cyclone DDS backends over RTPS on loopback: every message type (with a
// multi-chunk submap, a 200-keyframe descriptor batch and a 20k-point keyframe, all
// fragmented), transient-local history for late joiners, participant discovery; Fast DDS <->
// Fast DDS, Cyclone <-> Cyclone, Fast DDS <-> Cyclone, in one process and in two processes
// (tests/transport_peer.cpp). All participants use the default interfaces: loopback only.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>

#include "test_transport_common.hpp"
#include "transport/cyclone/cyclone_transport.hpp"
#include "transport/net_util.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/submap_codec.hpp"

extern char** environ;

using namespace frame::test;

namespace {

TransportConfig dds_config(const std::string& backend, int domain) {
  TransportConfig c;
  c.backend = backend;
  c.domain_id = domain;
  c.participant_name = "test_transport_dds";
  c.subscribe_keyframes = true;
  return c;
}

std::string tag(const char* what) { return std::string(what) + "-" + std::to_string(getpid()); }

// The other end in another process: tests/transport_peer.
class Peer {
 public:
  Peer(const std::string& backend, int domain, const std::string& mode, const std::string& t = "") {
    int in[2], out[2];
    if (pipe(in) != 0 || pipe(out) != 0) throw std::runtime_error("pipe");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, in[0], 0);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    posix_spawn_file_actions_addclose(&fa, in[1]);
    posix_spawn_file_actions_addclose(&fa, out[0]);
    const std::string dom = std::to_string(domain);
    std::vector<char*> argv{const_cast<char*>(FRAME_TRANSPORT_PEER), const_cast<char*>(backend.c_str()),
                            const_cast<char*>(dom.c_str()), const_cast<char*>(mode.c_str())};
    if (!t.empty()) argv.push_back(const_cast<char*>(t.c_str()));
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, FRAME_TRANSPORT_PEER, &fa, nullptr, argv.data(), environ) != 0)
      throw std::runtime_error("cannot start " FRAME_TRANSPORT_PEER);
    posix_spawn_file_actions_destroy(&fa);
    close(in[0]);
    close(out[1]);
    stdin_ = in[1];
    stdout_ = out[0];
  }
  ~Peer() {
    close(stdin_);  // the peer stops when its stdin closes
    for (int i = 0; i < 50; ++i) {
      if (waitpid(pid_, &status_, WNOHANG) == pid_) { close(stdout_); return; }
      usleep(100 * 1000);
    }
    kill(pid_, SIGKILL);
    waitpid(pid_, &status_, 0);
    close(stdout_);
  }
  bool ready(int seconds = 10) {
    std::string got;
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
    while (std::chrono::steady_clock::now() < end) {
      pollfd p{stdout_, POLLIN, 0};
      if (poll(&p, 1, 100) > 0) {
        char buf[64];
        const ssize_t n = read(stdout_, buf, sizeof buf);
        if (n <= 0) return false;
        got.append(buf, static_cast<std::size_t>(n));
        if (got.find("READY") != std::string::npos) return true;
      }
    }
    return false;
  }

 private:
  pid_t pid_ = -1;
  int stdin_ = -1, stdout_ = -1, status_ = 0;
};

// An in-process echo (same behaviour as transport_peer echo).
std::unique_ptr<Transport> start_echo(const TransportConfig& c) {
  auto t = make_transport(c);
  Transport* tp = t.get();
  Handlers h;
  h.on_descriptors = [tp](const DescriptorBatch& m, const Origin&) { auto e = m; e.robot_id = "echo-" + m.robot_id; safe([&] { tp->publish(e); }); };
  h.on_status = [tp](const Status& m, const Origin&) { auto e = m; e.robot_id = "echo-" + m.robot_id; safe([&] { tp->publish(e); }); };
  h.on_submap_request = [tp](const SubmapRequest& m, const Origin&) { auto e = m; e.requester = "echo-" + m.requester; safe([&] { tp->publish(e); }); };
  h.on_submap_chunk = [tp](const SubmapChunk& m, const Origin&) { auto e = m; e.requester = "echo-" + m.requester; safe([&] { tp->publish(e); }); };
  h.on_merge_result = [tp](const MergeResultMsg& m, const Origin&) { auto e = m; e.robot_id = "echo-" + m.robot_id; safe([&] { tp->publish(e); }); };
  h.on_keyframe = [tp](const KeyframeMsg& m, const Origin&) { auto e = m; e.robot_id = "echo-" + m.robot_id; safe([&] { tp->publish(e); }); };
  t->start(h);
  return t;
}

template <class T>
bool has(const std::vector<T>& v, const T& x) {
  for (const auto& y : v)
    if (same(y, x)) return true;
  return false;
}

// Publishes one message of every type from `a` (again every second, until its echo is back)
// and checks that the echo of each comes back intact.
void expect_echo_of_everything(Transport& a, Collector& ca, const std::string& robot,
                               double timeout_s = 15.0) {
  const auto batch = sample_batch(robot, 7, 200);  // 200 x 108 B: ~22 kB
  const auto status = sample_status(robot);
  const auto request = sample_request(robot, 77);
  frame::Cloud cloud;
  for (int i = 0; i < 40000; ++i)
    cloud.emplace_back(0.0007f * i - 14.f, 10.f * std::sin(0.01f * i), 5.f * std::cos(0.013f * i));
  auto chunks = encode_submap(cloud, Eigen::Vector3d(0.5, -0.25, 1.0), 30.f, request, 16384);
  ASSERT_EQ(chunks.size(), 3u);
  frame::transport::attach_w(chunks.front(), std::vector<float>(240, 0.375f));  // w rides on chunk 0
  chunks.front().w_codes[17] = 201;
  const auto merge = sample_merge(robot, "robot-b");
  const auto kf = sample_keyframe(robot, 20000);  // 240 kB

  auto e_batch = batch; e_batch.robot_id = "echo-" + robot;
  auto e_status = status; e_status.robot_id = "echo-" + robot;
  auto e_request = request; e_request.requester = "echo-" + robot;
  auto e_chunks = chunks;
  for (auto& c : e_chunks) c.requester = "echo-" + robot;
  auto e_merge = merge; e_merge.robot_id = "echo-" + robot;
  auto e_kf = kf; e_kf.robot_id = "echo-" + robot;

  bool got_batch = false, got_status = false, got_request = false, got_merge = false, got_kf = false;
  std::vector<bool> got_chunk(chunks.size(), false);
  auto all = [&] {
    bool chunks_ok = true;
    for (bool g : got_chunk) chunks_ok = chunks_ok && g;
    return got_batch && got_status && got_request && got_merge && got_kf && chunks_ok;
  };
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!all() && std::chrono::steady_clock::now() < end) {
    if (!got_batch) a.publish(batch);
    if (!got_status) a.publish(status);
    if (!got_request) a.publish(request);
    for (std::size_t i = 0; i < chunks.size(); ++i)
      if (!got_chunk[i]) a.publish(chunks[i]);
    if (!got_merge) a.publish(merge);
    if (!got_kf) a.publish(kf);
    ca.wait([&] {
      got_batch = has(ca.descriptors, e_batch);
      got_status = has(ca.status, e_status);
      got_request = has(ca.requests, e_request);
      for (std::size_t i = 0; i < chunks.size(); ++i) got_chunk[i] = has(ca.chunks, e_chunks[i]);
      got_merge = has(ca.merges, e_merge);
      got_kf = has(ca.keyframes, e_kf);
      return all();
    }, 1.0);
  }
  EXPECT_TRUE(got_batch) << "descriptor batch";
  EXPECT_TRUE(got_status) << "status";
  EXPECT_TRUE(got_request) << "submap request";
  for (std::size_t i = 0; i < chunks.size(); ++i) EXPECT_TRUE(got_chunk[i]) << "chunk " << i;
  EXPECT_TRUE(got_merge) << "merge result";
  EXPECT_TRUE(got_kf) << "keyframe";

  // Every message names its writer's participant as on_participant named it.
  {
    std::lock_guard<std::mutex> l(ca.m);
    ASSERT_FALSE(ca.origins.empty());
    for (const auto& o : ca.origins) {
      EXPECT_EQ(o.participant.size(), 32u) << o.participant;
      EXPECT_TRUE(ca.participants.count(o.participant)) << "origin " << o.participant << " is no participant seen";
    }
  }

  // The echoed chunks reassemble to the submap.
  SubmapReassembler re(77);
  {
    std::lock_guard<std::mutex> l(ca.m);
    for (const auto& c : ca.chunks) re.add(c);
  }
  EXPECT_TRUE(re.complete());
  EXPECT_EQ(re.points().size(), cloud.size());
}

// History published by `robot` before the reader existed: 3 batches (one of 200 keyframes)
// and 2 merge results.
void expect_history(Collector& c, const std::string& robot, double timeout_s = 10.0) {
  const bool ok = c.wait([&] {
    return has(c.descriptors, sample_batch(robot, 0, 200)) && has(c.descriptors, sample_batch(robot, 1, 5)) &&
           has(c.descriptors, sample_batch(robot, 2, 5)) && has(c.merges, sample_merge(robot, "robot-b")) &&
           has(c.merges, sample_merge(robot, "robot-c"));
  }, timeout_s);
  EXPECT_TRUE(ok) << "descriptors " << c.descriptors.size() << ", merges " << c.merges.size();
}

void publish_history(Transport& t, const std::string& robot) {
  t.publish(sample_batch(robot, 0, 200));
  t.publish(sample_batch(robot, 1, 5));
  t.publish(sample_batch(robot, 2, 5));
  t.publish(sample_merge(robot, "robot-b"));
  t.publish(sample_merge(robot, "robot-c"));
}

struct Pair {
  const char* a;
  const char* b;
};
std::string pair_name(const testing::TestParamInfo<Pair>& p) {
  return std::string(p.param.a) + "_" + p.param.b;
}
const Pair kPairs[] = {{"fastdds", "fastdds"}, {"cyclonedds", "cyclonedds"},
                       {"fastdds", "cyclonedds"}, {"cyclonedds", "fastdds"}};
int pair_index(const Pair& p) {
  for (int i = 0; i < 4; ++i)
    if (std::string(kPairs[i].a) == p.a && std::string(kPairs[i].b) == p.b) return i;
  return 0;
}

void PrintTo(const Pair& p, std::ostream* os) { *os << p.a << " -> " << p.b; }

class DdsPair : public testing::TestWithParam<Pair> {};

}  // namespace

TEST(TransportDds, BackendsAreBuilt) {
  const std::string b = available_backends();
  EXPECT_NE(b.find("fastdds"), std::string::npos) << b;
  EXPECT_NE(b.find("cyclonedds"), std::string::npos) << b;
  EXPECT_EQ(make_transport(dds_config("fastdds", 0))->backend(), "fastdds");
  EXPECT_EQ(make_transport(dds_config("cyclonedds", 0))->backend(), "cyclonedds");
}

TEST(TransportDds, UnknownInterfaceRefused) {
  auto c = dds_config("fastdds", 0);
  c.interfaces = {"no-such-if0"};
  EXPECT_THROW(make_transport(c), std::invalid_argument);
  c.backend = "cyclonedds";
  EXPECT_THROW(make_transport(c), std::invalid_argument);
}

TEST(TransportDds, DefaultConfigIsLoopbackOnly) {
  const TransportConfig c;  // defaults
  ASSERT_EQ(c.interfaces, std::vector<std::string>{"lo"});
  EXPECT_EQ(interface_addresses(c.interfaces), std::vector<std::string>{"127.0.0.1"});
  EXPECT_EQ(interface_addresses({}), std::vector<std::string>{"127.0.0.1"});
  EXPECT_TRUE(loopback_only(c.interfaces));
  const std::string xml = cyclone_config_xml(c);
  EXPECT_NE(xml.find("<Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/></Interfaces>"),
            std::string::npos) << xml;
  EXPECT_EQ(xml.find("Peers"), std::string::npos);
  auto p = c;
  p.peers = {"127.0.0.1", "127.0.0.2:7410"};
  const std::string xp = cyclone_config_xml(p);
  EXPECT_NE(xp.find("<Peer address=\"127.0.0.1\"/><Peer address=\"127.0.0.2:7410\"/>"), std::string::npos) << xp;
  p.peers = {"not-an-address"};
  EXPECT_THROW(cyclone_config_xml(p), std::invalid_argument);
  auto f = c;
  f.backend = "fastdds";
  f.discovery_server = "127.0.0.1:99999";
  EXPECT_THROW(make_transport(f), std::invalid_argument);
}

// One process, two transports: everything published by A comes back from B's echo.
TEST_P(DdsPair, InProcessEchoOfEveryType) {
  const int domain = test_domain(10 + pair_index(GetParam()));
  Collector ca;
  auto b = start_echo(dds_config(GetParam().b, domain));
  auto a = make_transport(dds_config(GetParam().a, domain));
  a->start(ca.handlers());
  ASSERT_TRUE(ca.wait([&] { return ca.alive_participants() >= 1; }, 10)) << "no participant discovered";
  expect_echo_of_everything(*a, ca, tag("inproc"));
  a->stop();
  b->stop();
}

// One process: B starts after A published, and receives A's transient-local history.
TEST_P(DdsPair, InProcessLateJoinerGetsHistory) {
  const int domain = test_domain(20 + pair_index(GetParam()));
  Collector ca, cb;
  const std::string robot = tag("writer");
  auto a = make_transport(dds_config(GetParam().a, domain));
  a->start(ca.handlers());
  publish_history(*a, robot);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto b = make_transport(dds_config(GetParam().b, domain));
  b->start(cb.handlers());
  expect_history(cb, robot);
  b->stop();
  a->stop();
}

// Two processes: the peer echoes everything.
TEST_P(DdsPair, TwoProcessEchoOfEveryType) {
  const int domain = test_domain(30 + pair_index(GetParam()));
  Peer peer(GetParam().b, domain, "echo");
  ASSERT_TRUE(peer.ready());
  Collector ca;
  auto a = make_transport(dds_config(GetParam().a, domain));
  a->start(ca.handlers());
  ASSERT_TRUE(ca.wait([&] { return ca.alive_participants() >= 1; }, 10)) << "no participant discovered";
  expect_echo_of_everything(*a, ca, tag("twoproc"));
  a->stop();
}

// Two processes: the peer publishes its history first; this process joins late.
TEST_P(DdsPair, TwoProcessLateJoinerGetsHistory) {
  const int domain = test_domain(40 + pair_index(GetParam()));
  const std::string robot = tag("peer");
  Peer peer(GetParam().b, domain, "history", robot);
  ASSERT_TRUE(peer.ready());
  Collector ca;
  auto a = make_transport(dds_config(GetParam().a, domain));
  a->start(ca.handlers());
  expect_history(ca, robot);
  a->stop();
}

// Participants appear and leave (the other end deletes its participant).
TEST_P(DdsPair, ParticipantAppearsAndLeaves) {
  const int domain = test_domain(50 + pair_index(GetParam()));
  Collector ca;
  auto a = make_transport(dds_config(GetParam().a, domain));
  a->start(ca.handlers());
  {
    Collector cb;
    auto b = make_transport(dds_config(GetParam().b, domain));
    b->start(cb.handlers());
    ASSERT_TRUE(ca.wait([&] { return ca.alive_participants() == 1; }, 10));
    ASSERT_TRUE(cb.wait([&] { return cb.alive_participants() == 1; }, 10));
    std::lock_guard<std::mutex> l(ca.m);
    std::lock_guard<std::mutex> l2(cb.m);
    EXPECT_NE(ca.participants.begin()->first, cb.participants.begin()->first);
    EXPECT_EQ(ca.participants.begin()->first.size(), 32u);
  }
  EXPECT_TRUE(ca.wait([&] { return ca.alive_participants() == 0; }, 12)) << "no leave seen";
  a->stop();
}

INSTANTIATE_TEST_SUITE_P(Transport, DdsPair, testing::ValuesIn(kPairs), pair_name);

// Origin: a Fast DDS and a Cyclone receiver name the writer of one message with the same
// string, which is the id both reported for that participant through on_participant; a
// writer of either vendor.
TEST(TransportDds, OriginIsTheSameStringOnBothVendors) {
  for (const char* writer_backend : {"fastdds", "cyclonedds"}) {
    SCOPED_TRACE(writer_backend);
    const int domain = test_domain(std::string(writer_backend) == "fastdds" ? 90 : 91);
    Collector cf, cc, cx;
    auto f = make_transport(dds_config("fastdds", domain));
    auto c = make_transport(dds_config("cyclonedds", domain));
    auto x = make_transport(dds_config(writer_backend, domain));
    f->start(cf.handlers());
    c->start(cc.handlers());
    x->start(cx.handlers());
    ASSERT_TRUE(cf.wait([&] { return cf.alive_participants() == 2; }, 10));
    ASSERT_TRUE(cc.wait([&] { return cc.alive_participants() == 2; }, 10));
    // Reliable, volatile: published until both readers have matched and received it.
    const auto request = sample_request(tag("origin"), 5);
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(15);
    bool got = false;
    while (!got && std::chrono::steady_clock::now() < end) {
      x->publish(request);
      got = cf.wait([&] { return !cf.requests.empty(); }, 0.5) && cc.wait([&] { return !cc.requests.empty(); }, 0.5);
    }
    ASSERT_TRUE(got) << "request not received by both";
    {
      // Released before stop(): the delivery threads still report participants leaving.
      std::lock_guard<std::mutex> lf(cf.m);
      std::lock_guard<std::mutex> lc(cc.m);
      const std::string from_f = cf.origins.at(0).participant, from_c = cc.origins.at(0).participant;
      EXPECT_EQ(from_f, from_c) << "Fast DDS and Cyclone name one writer differently";
      EXPECT_EQ(from_f.size(), 32u);
      // A participant it reported, and not itself: so the writer (f and c do not publish).
      EXPECT_TRUE(cf.participants.count(from_f)) << from_f;
      EXPECT_TRUE(cc.participants.count(from_c)) << from_c;
      for (const auto& o : cf.origins) EXPECT_EQ(o.participant, from_f);
      for (const auto& o : cc.origins) EXPECT_EQ(o.participant, from_c);
    }
    x->stop();
    c->stop();
    f->stop();
  }
}

// THE NETWORK RULE, checked on the wire: a raw Fast DDS observer (itself loopback-only)
// records the locators that participants of both backends announce in SPDP; every one must
// be loopback (127/8), the RTPS multicast group, or shared memory.
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

namespace {

struct LocatorObserver : eprosima::fastdds::dds::DomainParticipantListener {
  std::mutex m;
  std::condition_variable cv;
  std::vector<std::string> locators;
  int participants = 0;
  void on_participant_discovery(eprosima::fastdds::dds::DomainParticipant*,
                                eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override {
    if (info.status != eprosima::fastrtps::rtps::ParticipantDiscoveryInfo::DISCOVERED_PARTICIPANT) return;
    std::lock_guard<std::mutex> l(m);
    ++participants;
    auto add = [&](const eprosima::fastrtps::rtps::Locator_t& loc) {
      if (loc.kind == LOCATOR_KIND_SHM) locators.push_back("shm");
      else locators.push_back(eprosima::fastrtps::rtps::IPLocator::toIPv4string(loc));
    };
    for (const auto& l : info.info.metatraffic_locators.unicast) add(l);
    for (const auto& l : info.info.metatraffic_locators.multicast) add(l);
    for (const auto& l : info.info.default_locators.unicast) add(l);
    for (const auto& l : info.info.default_locators.multicast) add(l);
    cv.notify_all();
  }
};

}  // namespace

TEST(TransportDds, AnnouncedLocatorsAreLoopbackOnly) {
  namespace fdds = eprosima::fastdds::dds;
  const int domain = test_domain(60);
  LocatorObserver obs;
  fdds::DomainParticipantQos q = fdds::PARTICIPANT_QOS_DEFAULT;
  q.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  udp->interfaceWhiteList.push_back("127.0.0.1");
  q.transport().user_transports.push_back(udp);
  auto* p = fdds::DomainParticipantFactory::get_instance()->create_participant(domain, q, &obs);
  ASSERT_NE(p, nullptr);
  {
    Peer fast("fastdds", domain, "echo");
    Peer cyc("cyclonedds", domain, "echo");
    ASSERT_TRUE(fast.ready());
    ASSERT_TRUE(cyc.ready());
    std::unique_lock<std::mutex> l(obs.m);
    EXPECT_TRUE(obs.cv.wait_for(l, std::chrono::seconds(10), [&] { return obs.participants >= 2; }));
    EXPECT_FALSE(obs.locators.empty());
    std::string all;
    for (const auto& s : obs.locators) all += " " + s;
    std::printf("announced locators:%s\n", all.c_str());
    for (const auto& s : obs.locators)
      EXPECT_TRUE(s == "shm" || s.rfind("127.", 0) == 0 || s == "239.255.0.1") << "announced locator " << s;
  }
  fdds::DomainParticipantFactory::get_instance()->delete_participant(p);
}

// config.peers: unicast initial peers (Fast DDS) / Peers (Cyclone) on loopback, across vendors.
TEST(TransportDds, UnicastPeersAcrossVendors) {
  const int domain = test_domain(70);
  auto cb = dds_config("cyclonedds", domain);
  cb.peers = {"127.0.0.1"};
  auto ca = dds_config("fastdds", domain);
  ca.peers = {"127.0.0.1"};
  Collector col;
  auto b = start_echo(cb);
  auto a = make_transport(ca);
  a->start(col.handlers());
  ASSERT_TRUE(col.wait([&] { return col.alive_participants() >= 1; }, 10));
  expect_echo_of_everything(*a, col, tag("peers"));
  a->stop();
  b->stop();
}

// config.discovery_server: two Fast DDS clients discover each other through a server.
#include <fastdds/rtps/attributes/ServerAttributes.h>

TEST(TransportDds, FastddsDiscoveryServer) {
  namespace fdds = eprosima::fastdds::dds;
  namespace rtps = eprosima::fastrtps::rtps;
  const int domain = test_domain(80);
  const int port = 20000 + static_cast<int>(getpid() % 20000);
  fdds::DomainParticipantQos q = fdds::PARTICIPANT_QOS_DEFAULT;
  q.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  udp->interfaceWhiteList.push_back("127.0.0.1");
  q.transport().user_transports.push_back(udp);
  q.wire_protocol().builtin.discovery_config.discoveryProtocol = rtps::DiscoveryProtocol_t::SERVER;
  ASSERT_TRUE(eprosima::fastdds::rtps::get_server_client_default_guidPrefix(0, q.wire_protocol().prefix));
  rtps::Locator_t l;
  rtps::IPLocator::setIPv4(l, "127.0.0.1");
  l.port = static_cast<uint32_t>(port);
  q.wire_protocol().builtin.metatrafficUnicastLocatorList.push_back(l);
  auto* server = fdds::DomainParticipantFactory::get_instance()->create_participant(domain, q);
  ASSERT_NE(server, nullptr);
  {
    auto cfg = dds_config("fastdds", domain);
    cfg.discovery_server = "127.0.0.1:" + std::to_string(port);
    Peer peer("fastdds", domain, "echo");  // a SIMPLE-discovery participant: not seen by clients
    ASSERT_TRUE(peer.ready());
    Collector col;
    auto b = start_echo(cfg);
    auto a = make_transport(cfg);
    a->start(col.handlers());
    // The server and the other client.
    ASSERT_TRUE(col.wait([&] { return col.alive_participants() >= 2; }, 10));
    expect_echo_of_everything(*a, col, tag("ds"));
    {
      std::lock_guard<std::mutex> lock(col.m);
      EXPECT_EQ(col.alive_participants(), 2) << "a client saw more than the server and the other client";
    }
    a->stop();
    b->stop();
  }
  fdds::DomainParticipantFactory::get_instance()->delete_participant(server);
}

// A payload that does not deserialise (here: truncated, as a hostile participant can send
// under the right type name) is not delivered as a half-read message, and the messages
// after it are still delivered, on both vendors (Fast DDS: dropped after CheckedType reports
// the failure, and counted; Cyclone drops it inside the library).
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

namespace {

struct RawBytes {
  std::vector<uint8_t> bytes;
};

// Writes RawBytes as the whole serialized payload, encapsulation header included.
class RawType final : public eprosima::fastdds::dds::TopicDataType {
 public:
  RawType(const char* name, bool keyed = false, uint32_t max_size = 1024) {
    setName(name);
    m_typeSize = max_size;
    m_isGetKeyDefined = keyed;
    // As FRAME's own writers: no type information in discovery. The generated FRAME types in
    // this process register their TypeObjects under the same names, and Cyclone 0.10 refuses
    // an endpoint that announces Fast DDS 2.9.1's TYPE_INFORMATION (transport/README.md).
    auto_fill_type_information(false);
    auto_fill_type_object(false);
  }
  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* p) override {
    const auto& b = static_cast<RawBytes*>(data)->bytes;
    if (b.size() > p->max_size) return false;
    std::memcpy(p->data, b.data(), b.size());
    p->length = static_cast<uint32_t>(b.size());
    return true;
  }
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t*, void*) override { return false; }
  std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
    const auto n = static_cast<uint32_t>(static_cast<RawBytes*>(data)->bytes.size());
    return [n] { return n; };
  }
  void* createData() override { return new RawBytes(); }
  void deleteData(void* d) override { delete static_cast<RawBytes*>(d); }
  bool getKey(void*, eprosima::fastrtps::rtps::InstanceHandle_t* h, bool) override {
    if (!m_isGetKeyDefined) return false;
    for (int i = 0; i < 16; ++i) h->value[i] = static_cast<uint8_t>(i + 1);  // one instance
    return true;
  }
};

// A loopback-only raw participant with one writer of RawBytes.
struct HostileWriter {
  eprosima::fastdds::dds::DomainParticipant* participant = nullptr;
  eprosima::fastdds::dds::DataWriter* writer = nullptr;
  HostileWriter(int domain, const char* topic_name, const char* type_name, bool keyed, uint32_t max_size,
                bool transient_local) {
    namespace fdds = eprosima::fastdds::dds;
    fdds::DomainParticipantQos q = fdds::PARTICIPANT_QOS_DEFAULT;
    q.transport().use_builtin_transports = false;
    auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
    udp->interfaceWhiteList.push_back("127.0.0.1");
    q.transport().user_transports.push_back(udp);
    participant = fdds::DomainParticipantFactory::get_instance()->create_participant(domain, q);
    if (!participant) return;
    fdds::TypeSupport type(new RawType(type_name, keyed, max_size));
    if (type.register_type(participant) != ReturnCode_t::RETCODE_OK) return;
    auto* topic = participant->create_topic(topic_name, type_name, fdds::TOPIC_QOS_DEFAULT);
    auto* pub = participant->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
    if (!topic || !pub) return;
    fdds::DataWriterQos wq = fdds::DATAWRITER_QOS_DEFAULT;
    wq.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
    wq.durability().kind = transient_local ? fdds::TRANSIENT_LOCAL_DURABILITY_QOS : fdds::VOLATILE_DURABILITY_QOS;
    writer = pub->create_datawriter(topic, wq);
  }
  ~HostileWriter() {
    if (!participant) return;
    participant->delete_contained_entities();
    eprosima::fastdds::dds::DomainParticipantFactory::get_instance()->delete_participant(participant);
  }
};

}  // namespace

TEST(TransportDds, UndeserialisablePayloadIsDroppedAndDeliveryGoesOn) {
  namespace fdds = eprosima::fastdds::dds;
  for (const char* receiver : {"fastdds", "cyclonedds"}) {
    SCOPED_TRACE(receiver);
    const bool fast = std::string(receiver) == "fastdds";
    const int domain = test_domain(fast ? 92 : 93);
    Collector cr, ch;
    auto r = make_transport(dds_config(receiver, domain));
    auto h = make_transport(dds_config("fastdds", domain));
    r->start(cr.handlers());
    h->start(ch.handlers());

    // The hostile participant: loopback only, one writer of raw bytes on frame/submap_request.
    fdds::DomainParticipantQos q = fdds::PARTICIPANT_QOS_DEFAULT;
    q.transport().use_builtin_transports = false;
    auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
    udp->interfaceWhiteList.push_back("127.0.0.1");
    q.transport().user_transports.push_back(udp);
    auto* factory = fdds::DomainParticipantFactory::get_instance();
    auto* evil = factory->create_participant(domain, q);
    ASSERT_NE(evil, nullptr);
    fdds::TypeSupport type(new RawType("frame::idl::SubmapRequest"));
    ASSERT_EQ(type.register_type(evil), ReturnCode_t::RETCODE_OK);
    auto* topic = evil->create_topic("frame/submap_request", "frame::idl::SubmapRequest", fdds::TOPIC_QOS_DEFAULT);
    auto* pub = evil->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
    fdds::DataWriterQos wq = fdds::DATAWRITER_QOS_DEFAULT;
    wq.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
    wq.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
    auto* writer = pub->create_datawriter(topic, wq);
    ASSERT_NE(writer, nullptr);
    ASSERT_TRUE(cr.wait([&] { return cr.alive_participants() == 2; }, 10));

    // First a well-formed request from the hostile writer, until it arrives (matched).
    const RawBytes good{{0x00, 0x01, 0x00, 0x00, 2, 0, 0, 0, 'a', 0, 0, 0, 2, 0, 0, 0, 'b', 0, 0, 0,
                         5, 0, 0, 0, 1, 0, 0, 0, 0x00, 0x00, 0x20, 0x41}};  // a -> b, id 5, kf 1, 10 m
    auto is_good = [](const SubmapRequest& m) {
      return m.requester == "a" && m.responder == "b" && m.request_id == 5 && m.keyframe == 1 && m.radius == 10.f;
    };
    bool matched = false;
    for (int i = 0; i < 40 && !matched; ++i) {
      RawBytes g = good;
      writer->write(&g);
      matched = cr.wait([&] { return !cr.requests.empty(); }, 0.25);
    }
    ASSERT_TRUE(matched) << "the hostile writer never reached the reader";
    // Then a valid CDR little-endian header and a string claiming 2^31-1 bytes in a
    // 10-byte payload: the generated code stops and reports false on a half-read sample.
    RawBytes bad{{0x00, 0x01, 0x00, 0x00, 0xff, 0xff, 0xff, 0x7f, 'x', 'y'}};
    for (int i = 0; i < 20; ++i) writer->write(&bad);
    if (fast) {
      // Fast DDS drops it after our CheckedType reported the failure: counted.
      for (int i = 0; i < 100 && r->counters().receive_faults == 0; ++i)
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      EXPECT_GE(r->counters().receive_faults, 1u);
    }
    // An honest request after it still arrives.
    const auto honest = sample_request(tag("after-bad"), 7);
    bool got = false;
    for (int i = 0; i < 40 && !got; ++i) {
      h->publish(honest);
      got = cr.wait([&] { return has(cr.requests, honest); }, 0.25);
    }
    EXPECT_TRUE(got) << "no delivery after the bad payload";
    EXPECT_EQ(r->counters().handler_faults, 0u);
    {
      std::lock_guard<std::mutex> l(cr.m);
      for (const auto& m : cr.requests)
        EXPECT_TRUE(same(m, honest) || is_good(m)) << "a half-read request was delivered: '" << m.requester << "'";
    }
    r->stop();
    h->stop();
    evil->delete_contained_entities();
    factory->delete_participant(evil);
  }
}

// ---- the largest single allocation while g_track is set (this binary only) -------------
// GCC cannot see that the replaced operator new below is malloc-based and warns at every
// inlined delete; the pairing is correct.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
namespace {
std::atomic<bool> g_track{false};
std::atomic<std::size_t> g_largest{0};
}  // namespace
void* operator new(std::size_t n) {
  if (g_track.load(std::memory_order_relaxed)) {
    std::size_t cur = g_largest.load();
    while (n > cur && !g_largest.compare_exchange_weak(cur, n)) {
    }
  }
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

// A 1 MB DescriptorBatch payload claiming a million keyframes: fastcdr accepts the claim (one
// byte an element) and would allocate ~152 bytes a keyframe before finding the payload
// short. The Fast DDS backend refuses the claim before deserialising: counted as a receive
// fault, no large allocation, and an honest batch after it is delivered.
TEST(TransportDds, OverlongKeyframeClaimAllocatesNothingLarge) {
  const int domain = test_domain(94);
  Collector cr, ch;
  auto r = make_transport(dds_config("fastdds", domain));
  auto h = make_transport(dds_config("fastdds", domain));
  r->start(cr.handlers());
  h->start(ch.handlers());
  HostileWriter evil(domain, "frame/descriptors", "frame::idl::DescriptorBatch", true, 2u << 20, true);
  ASSERT_NE(evil.writer, nullptr);
  ASSERT_TRUE(cr.wait([&] { return cr.alive_participants() == 2; }, 10));
  RawBytes amp{{0x00, 0x01, 0x00, 0x00}};
  auto u32 = [&](uint32_t v) { for (int i = 0; i < 4; ++i) amp.bytes.push_back(static_cast<uint8_t>(v >> (8 * i))); };
  u32(2); amp.bytes.insert(amp.bytes.end(), {'x', 0, 0, 0});  // robot_id "x"
  u32(0);                                                     // batch
  u32(2); amp.bytes.insert(amp.bytes.end(), {'f', 0, 0, 0});  // backend "f"
  u32(0);                                                     // padding: origin is 8-aligned
  amp.bytes.resize(amp.bytes.size() + 3 * sizeof(double), 0);  // origin
  u32(1000000);                                               // keyframes claimed
  amp.bytes.resize(amp.bytes.size() + 1000000, 0);
  g_largest = 0;
  g_track = true;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(15);
  while (r->counters().receive_faults == 0 && std::chrono::steady_clock::now() < end) {
    evil.writer->write(&amp);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  const std::size_t largest = g_largest.load();
  g_track = false;
  EXPECT_GE(r->counters().receive_faults, 1u) << "the forged batch was never refused";
  EXPECT_LT(largest, std::size_t{16} << 20) << "one allocation of " << largest << " bytes";
  const auto honest = sample_batch(tag("after-amp"), 3, 5);
  bool got = false;
  for (int i = 0; i < 40 && !got; ++i) {
    h->publish(honest);
    got = cr.wait([&] { return has(cr.descriptors, honest); }, 0.25);
  }
  EXPECT_TRUE(got) << "no delivery after the forged batch";
  r->stop();
  h->stop();
}
