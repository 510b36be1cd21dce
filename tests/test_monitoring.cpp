// Monitoring, as the design promises: a participant with NO compiled FRAME types (this
// binary links neither frame_transport nor the generated code: tests/monitoring.cmake)
// discovers each FRAME topic's type through the XTypes type lookup service, from writers of
// either vendor (tests/monitoring_peer, a real FRAME transport in another process).
//   Cyclone DDS 0.10: the DCPSPublication builtin topic gives each writer's TypeInformation;
//     dds_create_topic_descriptor() fetches the TypeObjects with type lookup requests and
//     builds a descriptor, with which a topic and reader are created and samples decoded.
//   Fast DDS 2.9.1: on_type_information_received, then register_remote_type() asks the
//     writer's participant's type lookup server and returns a DynamicType.
// Loopback only. What a vendor cannot do in this version is asserted as such: FRAME's Fast
// DDS writers announce no type information, and a Fast DDS 2.9.1 monitor receives none from
// Cyclone's writers (why: transport/README.md "Monitoring").
#include "test_domain.hpp"
#include <gtest/gtest.h>

#ifdef FRAME_MONITORING_NOT_BUILT
TEST(TypeDiscovery, NeedsBothVendors) { GTEST_SKIP() << "Fast DDS or Cyclone DDS backend not built"; }
#else
#include <dds/dds.h>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/types/DynamicType.h>
#include <fastrtps/types/DynamicTypeMember.h>
#include <fastrtps/types/TypeObjectFactory.h>

#include <csignal>
#include <cstdlib>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

namespace {

namespace fdds = eprosima::fastdds::dds;
namespace ftypes = eprosima::fastrtps::types;

// The wire types of idl/frame.idl, with members a monitor must see (and the keys).
struct Expected {
  const char* topic;
  const char* type;
  std::vector<std::string> members;  // some of them
  std::vector<std::string> keys;
};
const std::vector<Expected> kTopics = {
    {"frame/descriptors", "frame::idl::DescriptorBatch", {"robot_id", "batch", "backend", "keyframes"}, {"robot_id", "batch"}},
    {"frame/status", "frame::idl::RobotStatus", {"robot_id", "version", "keyframes", "instance"}, {"robot_id"}},
    {"frame/submap_request", "frame::idl::SubmapRequest", {"requester", "responder", "radius"}, {}},
    {"frame/submap_reply", "frame::idl::SubmapChunk", {"requester", "chunk_count", "xyz", "crc32"}, {}},
    {"frame/merge_result", "frame::idl::MergeResult", {"robot_id", "peer_id", "T_own_peer"}, {"robot_id", "peer_id"}},
    {"frame/keyframes", "frame::idl::KeyframeInput", {"robot_id", "keyframe", "xyz"}, {}},
};

int test_domain(int offset) { return frame::test::claim_domain(offset); }

// The other process: a FRAME transport of `backend` publishing on every topic.
class Peer {
 public:
  Peer(const std::string& backend, int domain, const std::string& robot) {
    const std::string cmd = std::string(FRAME_MONITORING_PEER) + " " + backend + " " + std::to_string(domain) +
                            " 1 " + robot + " 200 > /dev/null";
    pipe_ = popen(cmd.c_str(), "w");
  }
  ~Peer() {
    if (pipe_) pclose(pipe_);  // closes its stdin: it stops
  }
  bool ok() const { return pipe_ != nullptr; }

 private:
  FILE* pipe_ = nullptr;
};

// ---- Cyclone DDS as the monitor -------------------------------------------------------

struct CycloneFound {
  std::string type_name;
  bool has_type_info = false;
  dds_return_t resolve = DDS_RETCODE_ERROR;  // dds_create_topic_descriptor
  std::string resolved_name;
  std::vector<std::string> keys;
  std::string first_sample_robot;  // decoded with the resolved descriptor (descriptors, status)
};

std::string cyclone_xml() {
  return "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/>"
         "</Interfaces><AllowMulticast>true</AllowMulticast></General><Discovery><ParticipantIndex>auto"
         "</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex></Discovery></Domain></CycloneDDS>";
}

// The first string member of a sample of a FRAME type is its publisher id (robot_id); with a
// resolved descriptor, Cyclone lays it out as a char* at offset 0.
std::string read_first_robot(dds_entity_t pp, const dds_topic_descriptor_t* desc, const char* topic, bool reliable_tl) {
  const dds_entity_t t = dds_create_topic(pp, desc, topic, nullptr, nullptr);
  if (t < 0) return "<dds_create_topic: " + std::string(dds_strretcode(t)) + ">";
  dds_qos_t* q = dds_create_qos();
  if (reliable_tl) {
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(5));
    dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 64);
  } else {
    dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  }
  const dds_entity_t r = dds_create_reader(pp, t, q, nullptr);
  dds_delete_qos(q);
  if (r < 0) return "<dds_create_reader: " + std::string(dds_strretcode(r)) + ">";
  std::string robot;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (robot.empty() && std::chrono::steady_clock::now() < end) {
    void* samples[1] = {nullptr};
    dds_sample_info_t info[1];
    const dds_return_t n = dds_take(r, samples, info, 1, 1);
    if (n > 0 && info[0].valid_data) {
      const char* first = *static_cast<char**>(samples[0]);
      robot = first ? first : "";
    }
    if (n > 0) {
      dds_return_loan(r, samples, n);
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  dds_delete(r);
  return robot;
}

std::map<std::string, CycloneFound> cyclone_discover(int domain, size_t topics, double seconds) {
  std::map<std::string, CycloneFound> found;
  const dds_entity_t d = dds_create_domain(static_cast<dds_domainid_t>(domain), cyclone_xml().c_str());
  if (d < 0) return found;
  const dds_entity_t pp = dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
  dds_guid_t self{};
  dds_get_guid(pp, &self);
  const dds_entity_t pubs = dds_create_reader(pp, DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr);
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (found.size() < topics && std::chrono::steady_clock::now() < end) {
    void* samples[16] = {nullptr};
    dds_sample_info_t infos[16];
    const dds_return_t n = dds_take(pubs, samples, infos, 16, 16);
    for (dds_return_t i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      auto* ep = static_cast<dds_builtintopic_endpoint_t*>(samples[i]);
      if (std::memcmp(ep->participant_key.v, self.v, 12) == 0) continue;  // our own writers (none)
      const std::string topic = ep->topic_name;
      if (topic.rfind("frame/", 0) != 0 || found.count(topic)) continue;
      CycloneFound f;
      f.type_name = ep->type_name;
      const dds_typeinfo_t* ti = nullptr;
      if (dds_builtintopic_get_endpoint_type_info(ep, &ti) == DDS_RETCODE_OK && ti) {
        f.has_type_info = true;
        dds_topic_descriptor_t* desc = nullptr;
        f.resolve = dds_create_topic_descriptor(DDS_FIND_SCOPE_GLOBAL, pp, ti, DDS_SECS(5), &desc);
        if (f.resolve == DDS_RETCODE_OK && desc) {
          f.resolved_name = desc->m_typename;
          for (uint32_t k = 0; k < desc->m_nkeys; ++k) f.keys.push_back(desc->m_keys[k].m_name);
          if (topic == "frame/descriptors") f.first_sample_robot = read_first_robot(pp, desc, topic.c_str(), true);
          if (topic == "frame/status") f.first_sample_robot = read_first_robot(pp, desc, topic.c_str(), false);
          dds_delete_topic_descriptor(desc);
        }
      }
      found[topic] = f;
    }
    if (n > 0) {
      dds_return_loan(pubs, samples, n);
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
  dds_delete(pp);
  dds_delete(d);
  return found;
}

// ---- Fast DDS as the monitor ------------------------------------------------------------

struct FastddsFound {
  std::string type_name;
  bool type_information = false;     // the writer's discovery data carried XTypes TypeInformation
  bool type_object = false;          // ... a complete TypeObject
  ftypes::ReturnCode_t request = ftypes::ReturnCode_t::RETCODE_ERROR;  // register_remote_type
  std::string resolved_name;         // the DynamicType built from the type lookup reply
  std::set<std::string> members;
};

// Fast DDS calls the listener on its discovery thread; register_remote_type() is called
// from the test's thread (called from the listener, it never returned here).
class FastddsMonitor : public fdds::DomainParticipantListener {
 public:
  void on_type_information_received(fdds::DomainParticipant*, const eprosima::fastrtps::string_255 topic,
                                    const eprosima::fastrtps::string_255 type_name,
                                    const ftypes::TypeInformation& info) override {
    const std::string t = topic.to_string();
    std::lock_guard<std::mutex> lock(mutex_);
    if (t.rfind("frame/", 0) != 0 || found_.count(t)) return;
    found_[t].type_name = type_name.to_string();
    found_[t].type_information = true;
    pending_.push_back({t, type_name.to_string(), info});
    cv_.notify_all();
  }

  // The writer's discovery data carried a complete TypeObject (Fast DDS's pre-1.2 way).
  void on_type_discovery(fdds::DomainParticipant*, const eprosima::fastrtps::rtps::SampleIdentity&,
                         const eprosima::fastrtps::string_255& topic, const ftypes::TypeIdentifier*,
                         const ftypes::TypeObject*, ftypes::DynamicType_ptr type) override {
    const std::string t = topic.to_string();
    std::lock_guard<std::mutex> lock(mutex_);
    if (t.rfind("frame/", 0) != 0 || !type) return;
    auto& f = found_[t];
    f.type_object = true;
    if (f.type_name.empty()) f.type_name = type->get_name();
    if (f.resolved_name.empty()) {
      f.resolved_name = type->get_name();
      std::map<std::string, ftypes::DynamicTypeMember*> members;
      type->get_all_members_by_name(members);
      for (const auto& [m, unused] : members) f.members.insert(m);
    }
    cv_.notify_all();
  }

  std::map<std::string, FastddsFound> run(fdds::DomainParticipant* p, double seconds) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    std::unique_lock<std::mutex> lock(mutex_);
    while (std::chrono::steady_clock::now() < end) {
      while (!pending_.empty()) {
        Pending x = std::move(pending_.front());
        pending_.erase(pending_.begin());
        lock.unlock();
        std::function<void(const std::string&, const ftypes::DynamicType_ptr)> done =
            [this, t = x.topic](const std::string& name, const ftypes::DynamicType_ptr type) {
              std::lock_guard<std::mutex> l(mutex_);
              auto& f = found_[t];
              f.resolved_name = name;
              if (type) {
                std::map<std::string, ftypes::DynamicTypeMember*> members;
                type->get_all_members_by_name(members);
                for (const auto& [m, unused] : members) f.members.insert(m);
              }
              cv_.notify_all();
            };
        const auto rc = p->register_remote_type(x.info, x.type_name, done);
        lock.lock();
        found_[x.topic].request = rc;
      }
      bool complete = found_.size() >= kTopics.size();
      for (const auto& [t, f] : found_)
        if (f.resolved_name.empty()) complete = false;
      if (complete) break;
      cv_.wait_for(lock, std::chrono::milliseconds(100));
    }
    return found_;
  }

 private:
  struct Pending {
    std::string topic, type_name;
    ftypes::TypeInformation info;
  };
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<Pending> pending_;
  std::map<std::string, FastddsFound> found_;
};

std::map<std::string, FastddsFound> fastdds_discover(int domain, double seconds) {
  FastddsMonitor monitor;
  fdds::DomainParticipantQos q = fdds::PARTICIPANT_QOS_DEFAULT;
  q.name("frame-monitor");
  q.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  udp->interfaceWhiteList.push_back("127.0.0.1");
  q.transport().user_transports.push_back(udp);
  q.wire_protocol().builtin.typelookup_config.use_client = true;
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  fdds::DomainParticipant* p = factory->create_participant(domain, q, &monitor, fdds::StatusMask::none());
  if (!p) return {};
  auto found = monitor.run(p, seconds);
  p->set_listener(nullptr);
  factory->delete_participant(p);
  return found;
}

// Nothing of FRAME's types is in this process: what is found was found on the wire.
TEST(TypeDiscovery, NoFrameTypeCompiledIn) {
  for (const auto& e : kTopics) {
    EXPECT_EQ(ftypes::TypeObjectFactory::get_instance()->get_type_information(e.type), nullptr) << e.type;
    EXPECT_EQ(ftypes::TypeObjectFactory::get_instance()->get_type_identifier(e.type), nullptr) << e.type;
  }
}

// Cyclone writers -> Cyclone monitor: every type through type lookup, samples decoded with it.
TEST(TypeDiscovery, CycloneMonitorResolvesEveryTypeOfCycloneWriters) {
  const int domain = test_domain(1);
  Peer peer("cyclonedds", domain, "robot-m");
  ASSERT_TRUE(peer.ok());
  const auto found = cyclone_discover(domain, kTopics.size(), 20.0);
  for (const auto& e : kTopics) {
    SCOPED_TRACE(e.topic);
    auto it = found.find(e.topic);
    ASSERT_NE(it, found.end()) << "no publication discovered";
    const CycloneFound& f = it->second;
    std::printf("cyclone monitor <- cyclone writer: %-22s type %-28s typeinfo %d lookup %s keys %zu sample of '%s'\n",
                e.topic, f.type_name.c_str(), f.has_type_info, dds_strretcode(f.resolve), f.keys.size(),
                f.first_sample_robot.c_str());
    EXPECT_EQ(f.type_name, e.type);
    ASSERT_TRUE(f.has_type_info) << "the writer announced no XTypes TypeInformation";
    ASSERT_EQ(f.resolve, DDS_RETCODE_OK) << "type lookup did not resolve the type";
    EXPECT_EQ(f.resolved_name, e.type);
    EXPECT_EQ(f.keys, e.keys);
    if (std::string(e.topic) == "frame/descriptors" || std::string(e.topic) == "frame/status") {
      EXPECT_EQ(f.first_sample_robot, "robot-m") << "a sample decoded with the discovered type";
    }
  }
}

// FRAME's Fast DDS writers announce no type information (transport/README.md "Monitoring"):
// a Cyclone monitor sees every publication, its type name and QoS, but cannot resolve it.
TEST(TypeDiscovery, FastddsWritersAnnounceNoTypeInformation) {
  const int domain = test_domain(2);
  Peer peer("fastdds", domain, "robot-m");
  ASSERT_TRUE(peer.ok());
  const auto found = cyclone_discover(domain, kTopics.size(), 20.0);
  for (const auto& e : kTopics) {
    SCOPED_TRACE(e.topic);
    auto it = found.find(e.topic);
    ASSERT_NE(it, found.end()) << "no publication discovered";
    EXPECT_EQ(it->second.type_name, e.type);
    EXPECT_FALSE(it->second.has_type_info);
  }
}

// Fast DDS 2.9.1 as the monitor of FRAME's writers: it receives no type of either vendor
// (Fast DDS writers send none; Cyclone's TypeInformation never reaches the listener).
TEST(TypeDiscovery, FastddsMonitorGetsNoTypeFromFrameWriters) {
  for (const std::string writer : {"fastdds", "cyclonedds"}) {
    const int domain = test_domain(writer == "fastdds" ? 5 : 6);
    Peer peer(writer, domain, "robot-m");
    const auto found = fastdds_discover(domain, 8.0);
    EXPECT_TRUE(found.empty()) << writer << ": " << found.size() << " types received";
  }
}

}  // namespace
#endif  // FRAME_MONITORING_NOT_BUILT
