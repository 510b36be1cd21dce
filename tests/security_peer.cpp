// The other process of tests/test_security.cpp: one DDS participant (secured or not) that
// publishes a DescriptorBatch and a MergeResult for each robot id it claims, every
// 300 ms, and prints each (topic, publisher field) it receives once:
//   started | start failed: WHAT | got descriptors ROBOT | got merge ROBOT
// Arguments key=value: backend domain robot seconds claims=a,b swarm=a,b,c [keyframes=3
// a batch] and, to
// enable security, ca cert key pca gov perm (file paths). Loopback only (the default).
// mode=daemon: robot `robot`'s daemon of tests/security_daemon.hpp; prints
//   merged ROBOT <- PEER accurate|inaccurate T_ERR_M R_ERR_DEG | not merged
// raw=1: an attacker without credentials written with Fast DDS's own API, not FRAME's
// transport: it reads every partition ("*") and writes in the partition of the robot it
// claims, so only authentication can keep it out.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>

#include "frame.h"
#include "framePubSubTypes.h"
#include "security_daemon.hpp"
#include "test_transport_common.hpp"
#include "transport/topics.hpp"

using namespace frame::test;

namespace {

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string x;
  while (std::getline(in, x, ','))
    if (!x.empty()) out.push_back(x);
  return out;
}

std::mutex g_print;
std::set<std::string> g_seen;

void got(const std::string& line) {
  std::lock_guard<std::mutex> l(g_print);
  if (!g_seen.insert(line).second) return;
  std::printf("got %s\n", line.c_str());
  std::fflush(stdout);
}

namespace dds = eprosima::fastdds::dds;

template <class Idl>
struct RawListener : dds::DataReaderListener {
  std::string topic;
  eprosima::fastrtps::rtps::GuidPrefix_t self;  // its own samples come back: not news
  void on_data_available(dds::DataReader* r) override {
    Idl x;
    dds::SampleInfo info;
    while (r->take_next_sample(&x, &info) == ReturnCode_t::RETCODE_OK)
      if (info.valid_data && info.sample_identity.writer_guid().guidPrefix != self)
        got(topic + " " + x.robot_id());
  }
};

// No credentials, every partition, reliable transient-local readers (history too).
int run_raw(int domain, const std::vector<std::string>& claims, double seconds) {
  dds::DomainParticipantQos pq = dds::PARTICIPANT_QOS_DEFAULT;
  pq.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  udp->interfaceWhiteList.push_back("127.0.0.1");
  pq.transport().user_transports.push_back(udp);
  auto* f = dds::DomainParticipantFactory::get_instance();
  dds::DomainParticipant* p = f->create_participant(domain, pq);
  if (!p) {
    std::printf("start failed: raw participant\n");
    return 0;
  }
  dds::TypeSupport tb(new frame::idl::DescriptorBatchPubSubType());
  dds::TypeSupport tm(new frame::idl::MergeResultPubSubType());
  tb.register_type(p);
  tm.register_type(p);
  dds::Topic* topic_b = p->create_topic(frame::transport::kTopicDescriptors, tb.get_type_name(), dds::TOPIC_QOS_DEFAULT);
  dds::Topic* topic_m = p->create_topic(frame::transport::kTopicMergeResult, tm.get_type_name(), dds::TOPIC_QOS_DEFAULT);
  dds::SubscriberQos sq = dds::SUBSCRIBER_QOS_DEFAULT;
  sq.partition().push_back("*");
  dds::Subscriber* sub = p->create_subscriber(sq);
  dds::PublisherQos wq = dds::PUBLISHER_QOS_DEFAULT;
  if (!claims.empty()) wq.partition().push_back(claims[0].c_str());
  dds::Publisher* pub = p->create_publisher(wq);
  dds::DataReaderQos rq = dds::DATAREADER_QOS_DEFAULT;
  rq.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
  rq.durability().kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
  rq.endpoint().history_memory_policy = eprosima::fastrtps::rtps::DYNAMIC_REUSABLE_MEMORY_MODE;
  RawListener<frame::idl::DescriptorBatch> lb;
  lb.topic = "descriptors";
  RawListener<frame::idl::MergeResult> lm;
  lm.topic = "merge";
  lb.self = lm.self = p->guid().guidPrefix;
  sub->create_datareader(topic_b, rq, &lb);
  sub->create_datareader(topic_m, rq, &lm);
  dds::DataWriterQos dq = dds::DATAWRITER_QOS_DEFAULT;
  dq.durability().kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
  dq.endpoint().history_memory_policy = eprosima::fastrtps::rtps::DYNAMIC_REUSABLE_MEMORY_MODE;
  dds::DataWriter* w = pub->create_datawriter(topic_m, dq);
  std::printf("started\n");
  std::fflush(stdout);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    for (const auto& who : claims) {
      frame::idl::MergeResult m;
      m.robot_id(who);
      m.peer_id("robot9");
      m.status("merged");
      if (w) w->write(&m);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  p->delete_contained_entities();
  f->delete_participant(p);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> a;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    const auto eq = s.find('=');
    if (eq == std::string::npos) {
      std::fprintf(stderr, "security_peer: bad argument %s\n", s.c_str());
      return 2;
    }
    a[s.substr(0, eq)] = s.substr(eq + 1);
  }
  TransportConfig c;
  c.backend = a["backend"];
  c.domain_id = std::stoi(a["domain"]);
  c.robot_id = a["robot"];
  c.participant_name = "security_peer-" + c.robot_id;
  c.swarm_robots = split(a["swarm"]);
  if (a.count("cert")) {
    c.security.enabled = true;
    c.security.identity_ca = a["ca"];
    c.security.certificate = a["cert"];
    c.security.private_key = a["key"];
    c.security.permissions_ca = a["pca"];
    c.security.governance = a["gov"];
    c.security.permissions = a["perm"];
  }
  const double seconds = std::stod(a["seconds"]);
  const std::vector<std::string> claims = split(a["claims"]);
  const int keyframes = a.count("keyframes") ? std::stoi(a["keyframes"]) : 3;
  if (a["raw"] == "1") return run_raw(c.domain_id, claims, seconds);
  if (a["mode"] == "daemon") {
    try {
      const frame::sim::SimOutput simout = secured_swarm_sim();
      size_t index = simout.robots.size();
      for (size_t i = 0; i < simout.robots.size(); ++i)
        if (simout.robots[i].name == c.robot_id) index = i;
      if (index == simout.robots.size()) {
        std::printf("start failed: no simulated robot %s\n", c.robot_id.c_str());
        return 0;
      }
      const SecuredMerge m = run_secured_daemon(simout, index, c, seconds, 3.0);
      if (m.merged)
        std::printf("merged %s <- %s %s %.3f m %.3f deg after %.1f s\n", c.robot_id.c_str(), m.peer.c_str(),
                    m.t_err_m < 0.10 && m.r_err_deg < 0.5 ? "accurate" : "inaccurate", m.t_err_m, m.r_err_deg,
                    m.seconds);
      else
        std::printf("not merged\n");
    } catch (const std::exception& e) {
      std::printf("start failed: %s\n", e.what());
    }
    std::fflush(stdout);
    return 0;
  }

  Handlers h;
  h.on_descriptors = [](const DescriptorBatch& m, const Origin&) { got("descriptors " + m.robot_id); };
  h.on_merge_result = [](const MergeResultMsg& m, const Origin&) { got("merge " + m.robot_id); };
  std::unique_ptr<Transport> t;
  try {
    t = make_transport(c);
    t->start(h);
  } catch (const std::exception& e) {
    std::printf("start failed: %s\n", e.what());
    std::fflush(stdout);
    return 0;
  }
  std::printf("started\n");
  std::fflush(stdout);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  uint32_t batch = 0;
  while (std::chrono::steady_clock::now() < end) {
    for (const auto& who : claims) {
      try {
        t->publish(sample_batch(who, batch, keyframes));
        t->publish(sample_merge(who, "robot9"));
      } catch (const std::exception& e) {
        std::fprintf(stderr, "security_peer: publish failed: %s\n", e.what());
      }
    }
    ++batch;
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  // Said before and after, so that a peer killed for not ending shows where it was stuck.
  std::printf("stopping\n");
  std::fflush(stdout);
  t->stop();
  std::printf("stopped\n");
  std::fflush(stdout);
  std::printf("identity_mismatch %llu\n",
              static_cast<unsigned long long>(c.security.counters->identity_mismatch.load()));
  std::fflush(stdout);
  return 0;
}
