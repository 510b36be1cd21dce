// Fast DDS backend: one DomainParticipant, one DataWriter and one DataReader a topic.
// Transports: UDPv4 restricted (interfaceWhiteList) to the addresses of config.interfaces
// (default: lo -> 127.0.0.1) plus shared memory; the builtin transports are off, so nothing
// is bound to or sent from another interface. Set programmatically, not through XML.
#include "transport/fastdds/fastdds_transport.hpp"

#include <array>
#include <atomic>
#include <cstdio>
#include <mutex>
#include <shared_mutex>
#include <stdexcept>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/attributes/ServerAttributes.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>
#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>

#include <spdlog/spdlog.h>

#include "frame.h"
#include "framePubSubTypes.h"
#include "transport/dispatcher.hpp"
#include "transport/fastdds/cdr_plausible.hpp"
#include "transport/fastdds/idl_map.hpp"
#include "transport/fastdds_participant.hpp"
#include "transport/net_util.hpp"
#include "transport/security.hpp"
#include "transport/topics.hpp"
#include "transport/validate.hpp"
#include "transport/wire.hpp"

namespace frame::transport {
namespace {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
namespace idl = frame::idl;

using fastdds_map::from_idl;
using fastdds_map::IdlOf;
using fastdds_map::to_idl;

std::string guid_string(const rtps::GUID_t& g) {
  char buf[33];
  for (int i = 0; i < 12; ++i) std::snprintf(buf + 2 * i, 3, "%02x", g.guidPrefix.value[i]);
  for (int i = 0; i < 4; ++i) std::snprintf(buf + 24 + 2 * i, 3, "%02x", g.entityId.value[i]);
  return std::string(buf, 32);
}

// ---- QoS (transport/topics.hpp) --------------------------------------------------------

template <class Qos>
void apply(Qos& q, const TopicQos& t) {
  q.reliability().kind = t.reliable ? dds::RELIABLE_RELIABILITY_QOS : dds::BEST_EFFORT_RELIABILITY_QOS;
  q.durability().kind = t.transient_local ? dds::TRANSIENT_LOCAL_DURABILITY_QOS : dds::VOLATILE_DURABILITY_QOS;
  q.history().kind = t.keep_all ? dds::KEEP_ALL_HISTORY_QOS : dds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = t.depth;
  q.resource_limits().max_samples_per_instance = t.keep_all ? t.max_samples : t.depth;
  // Fast DDS spells "unlimited" 0 here (-1 breaks the keep-last arithmetic of its history).
  q.resource_limits().max_instances = 0;
  q.resource_limits().max_samples = t.keep_all ? t.max_samples : 0;
  q.resource_limits().allocated_samples = 8;
  // Unbounded types: payloads sized a sample, not the (fake) maximum of fastddsgen.
  q.endpoint().history_memory_policy = rtps::DYNAMIC_REUSABLE_MEMORY_MODE;
}

class FastddsTransport;

// The remote writer's participant, formatted as on_participant formats a participant GUID
// (prefix + participant entity id): the same string for the same remote participant.
Origin origin_of(const dds::SampleInfo& info) {
  const rtps::GUID_t participant(info.sample_identity.writer_guid().guidPrefix, rtps::c_EntityId_RTPSParticipant);
  return Origin{guid_string(participant)};
}

// What a receive thread tells the transport about faults it absorbed.
struct ReceiveFaults {
  std::atomic<uint64_t> count{0};
  void add(const char* topic, const char* what) noexcept {
    const uint64_t n = ++count;
    try {
      if (log_this_one(n))
        spdlog::error("fastdds: a sample of {} could not be taken or mapped ({}): dropped (receive fault {})",
                      topic, what, n);
    } catch (...) {
    }
  }
};

// One reader a topic; hands samples of type Idl, mapped to Msg, to `sink`.
class ReaderBase : public dds::DataReaderListener {
 public:
  dds::DataReader* reader = nullptr;
};

template <class Idl, class Msg>
class Reader final : public ReaderBase {
 public:
  // `partition`: the secured case (samples must name it as their publisher); "" = none.
  Reader(const char* topic, const rtps::GuidPrefix_t& self, ReceiveFaults* faults,
         std::function<void(Msg&&, Origin&&)> sink, std::string partition = {},
         std::shared_ptr<SecurityCounters> counters = {})
      : topic_(topic), self_(self), faults_(faults), sink_(std::move(sink)), partition_(std::move(partition)),
        counters_(std::move(counters)) {}

  // Runs on a Fast DDS receive thread: take_each lets nothing escape. A sample that throws
  // while being taken or mapped is counted and dropped.
  void on_data_available(dds::DataReader* r) override {
    take_each<Idl>(
        r,
        [this](Idl&& sample, const dds::SampleInfo& info) {
          // Also delivered locally by DDS: drop what this participant published itself.
          if (info.sample_identity.writer_guid().guidPrefix == self_) return;
          Msg m = from_idl<Msg>(sample);
          if (!publisher_matches_partition(m, partition_, counters_.get())) return;
          sink_(std::move(m), origin_of(info));
        },
        [this] { faults_->add(topic_, "the payload does not deserialise"); },
        [this](const char* what) { faults_->add(topic_, what); });
  }

 private:
  const char* topic_;
  rtps::GuidPrefix_t self_;
  ReceiveFaults* faults_;
  std::function<void(Msg&&, Origin&&)> sink_;
  std::string partition_;
  std::shared_ptr<SecurityCounters> counters_;
};

class FastddsTransport final : public Transport, public dds::DomainParticipantListener {
 public:
  explicit FastddsTransport(const TransportConfig& config) : config_(config), dispatcher_("fastdds") {
    // Fail early on a bad interface or peer, before anything is created.
    addresses_ = interface_addresses(config_.interfaces);
    for (const auto& p : config_.peers) parse_host_port(p);
    if (!config_.discovery_server.empty()) parse_host_port(config_.discovery_server);
    check_security(config_);
  }
  ~FastddsTransport() override { stop(); }

  std::string backend() const override { return "fastdds"; }

  void start(const Handlers& handlers) override {
    std::unique_lock<std::shared_mutex> lock(mutex_);
    if (participant_) return;
    dispatcher_.start(handlers);
    auto* factory = dds::DomainParticipantFactory::get_instance();
    participant_ = factory->create_participant(config_.domain_id, participant_qos(), this,
                                               dds::StatusMask::none());
    if (!participant_) {
      dispatcher_.stop();
      throw std::runtime_error("fastdds: cannot create participant on domain " +
                               std::to_string(config_.domain_id));
    }
    self_ = participant_->guid().guidPrefix;
    // Secured: writers in the own robot's partition, a subscriber a swarm robot.
    dds::PublisherQos pq = dds::PUBLISHER_QOS_DEFAULT;
    if (config_.security.enabled) pq.partition().push_back(config_.robot_id.c_str());
    publisher_ = participant_->create_publisher(pq);
    if (config_.security.enabled) {
      for (const auto& robot : reader_partitions(config_)) {
        dds::SubscriberQos sq = dds::SUBSCRIBER_QOS_DEFAULT;
        sq.partition().push_back(robot.c_str());
        dds::Subscriber* sub = participant_->create_subscriber(sq);
        if (!sub) fail("subscriber of partition " + robot);
        subscribers_.push_back({sub, robot});
      }
    } else {
      dds::Subscriber* sub = participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
      if (sub) subscribers_.push_back({sub, std::string()});
    }
    if (!publisher_ || subscribers_.empty()) fail("publisher/subscriber");

    for_each_message([this](auto tag) {
      using Msg = typename decltype(tag)::type;
      endpoints_[Wire<Msg>::index] = make_endpoints<Msg>();
    });
  }

  void stop() override {
    // First the handlers' thread (a handler may be inside publish(), which needs mutex_).
    dispatcher_.stop();
    std::unique_lock<std::shared_mutex> lock(mutex_);
    if (!participant_) return;
    for (auto& e : endpoints_)
      for (auto& r : e.readers)
        if (r && r->reader) r->reader->set_listener(nullptr);
    participant_->set_listener(nullptr);
    participant_->delete_contained_entities();
    dds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
    participant_ = nullptr;
    publisher_ = nullptr;
    subscribers_.clear();
    for (auto& e : endpoints_) e = Endpoints{};
  }

#define FRAME_OVERRIDE_PUBLISH(Msg, ...) \
  void publish(const Msg& m) override { write(endpoints_[Wire<Msg>::index], to_idl(m)); }
  FRAME_WIRE_MESSAGES(FRAME_OVERRIDE_PUBLISH)
#undef FRAME_OVERRIDE_PUBLISH

  TransportCounters counters() const override {
    TransportCounters c;
    c.handler_faults = dispatcher_.handler_faults();
    c.dropped = dispatcher_.dropped();
    c.receive_faults = receive_faults_.count.load();
    return c;
  }

  // DomainParticipantListener
  void on_participant_discovery(dds::DomainParticipant*,
                                rtps::ParticipantDiscoveryInfo&& info) override {
    if (info.info.m_guid.guidPrefix == self_) return;
    bool alive;
    switch (info.status) {
      case rtps::ParticipantDiscoveryInfo::DISCOVERED_PARTICIPANT: alive = true; break;
      case rtps::ParticipantDiscoveryInfo::REMOVED_PARTICIPANT:
      case rtps::ParticipantDiscoveryInfo::DROPPED_PARTICIPANT: alive = false; break;
      default: return;
    }
    try {
      dispatcher_.participant(guid_string(info.info.m_guid), alive);
    } catch (...) {
      receive_faults_.add("participant discovery", "could not queue the event");
    }
  }

 private:
  struct Endpoints {
    dds::Topic* topic = nullptr;
    dds::DataWriter* writer = nullptr;
    std::vector<std::unique_ptr<ReaderBase>> readers;  // one a subscriber (partition)
  };
  struct PartitionSubscriber {
    dds::Subscriber* subscriber = nullptr;
    std::string partition;  // "" = unsecured, no partition
  };

  static std::string partition_label(const std::string& partition) {
    return partition.empty() ? std::string() : " in partition " + partition;
  }

  [[noreturn]] void fail(const std::string& what) {
    throw std::runtime_error("fastdds: cannot create " + what);
  }

  dds::DomainParticipantQos participant_qos() const {
    dds::DomainParticipantQos q = dds::PARTICIPANT_QOS_DEFAULT;
    q.name(config_.participant_name);
    if (config_.security.enabled)
      for (const auto& [name, value] : fastdds_security_properties(config_.security))
        q.properties().properties().emplace_back(name, value);
    // THE NETWORK RULE: only the configured interfaces (default loopback), no builtin
    // transports (they would bind every interface): transport/fastdds_participant.hpp.
    use_only(q, addresses_, config_.shared_memory)->maxInitialPeersRange = 16;

    auto& b = q.wire_protocol().builtin;
    if (!config_.peers.empty()) {
      // Explicit initial peers replace the default (multicast) list: keep multicast too.
      rtps::Locator_t mc;
      const auto* g = kDiscoveryMulticastGroup;
      rtps::IPLocator::setIPv4(mc, g[0], g[1], g[2], g[3]);
      mc.port = static_cast<uint32_t>(discovery_multicast_port(config_.domain_id));
      b.initialPeersList.push_back(mc);
      for (const auto& p : config_.peers) {
        const HostPort hp = parse_host_port(p);
        rtps::Locator_t l;
        rtps::IPLocator::setIPv4(l, hp.host);
        l.port = hp.port;  // 0: the well-known ports of participant ids 0..15
        b.initialPeersList.push_back(l);
      }
    }
    if (!config_.discovery_server.empty()) {
      const HostPort hp = parse_host_port(config_.discovery_server);
      eprosima::fastdds::rtps::RemoteServerAttributes server;
      eprosima::fastdds::rtps::get_server_client_default_guidPrefix(0, server.guidPrefix);
      rtps::Locator_t l;
      rtps::IPLocator::setIPv4(l, hp.host);
      l.port = hp.port ? hp.port : kDiscoveryServerPort;
      server.metatrafficUnicastLocatorList.push_back(l);
      b.discovery_config.discoveryProtocol = rtps::DiscoveryProtocol_t::CLIENT;
      b.discovery_config.m_DiscoveryServers.push_back(server);
    }
    b.discovery_config.leaseDuration = {kDiscoveryLeaseS, 0};
    b.discovery_config.leaseDuration_announcementperiod = {kDiscoveryAnnouncementS, 0};
    return q;
  }

  // The topic, writer and readers of message Msg (its row of FRAME_WIRE_MESSAGES).
  template <class Msg>
  Endpoints make_endpoints() {
    using Idl = typename IdlOf<Msg>::type;
    const char* name = Wire<Msg>::topic;
    const TopicQos tq = Wire<Msg>::qos(config_);
    const bool subscribe = Wire<Msg>::subscribed(config_);
    Endpoints e;
    // No type information in discovery, on purpose (tests/test_monitoring.cpp): Cyclone DDS
    // 0.10 rejects Fast DDS 2.9.1's TYPE_INFORMATION parameter, and with it the endpoint (no
    // mixed-vendor match); a complete TYPE_OBJECT makes Fast DDS 2.9.1 participants without
    // FRAME's types crash in TypeObjectFactory. transport/README.md "Monitoring".
    auto* type_ptr = new typename IdlOf<Msg>::pubsub();
    type_ptr->auto_fill_type_information(false);
    type_ptr->auto_fill_type_object(false);
    // Payloads are checked (cdr_plausible.hpp) before the generated code reads them.
    dds::TypeSupport type(new CheckedType<Idl, plausible<Idl>>(type_ptr));
    if (type.register_type(participant_) != ReturnCode_t::RETCODE_OK) fail(std::string("type of ") + name);
    e.topic = participant_->create_topic(name, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    if (!e.topic) fail(std::string("topic ") + name);

    dds::DataWriterQos wq = dds::DATAWRITER_QOS_DEFAULT;
    apply(wq, tq);
    wq.reliable_writer_qos().times.heartbeatPeriod = {kHeartbeatPeriodMs / 1000,
                                                      (kHeartbeatPeriodMs % 1000) * 1000u * 1000u};
    wq.reliability().max_blocking_time = {kWriterMaxBlockingS, 0};
    e.writer = publisher_->create_datawriter(e.topic, wq);
    // Secured: refused when the permissions do not allow this robot's partition.
    if (!e.writer) fail(std::string("writer of ") + name + partition_label(config_.security.enabled ? config_.robot_id : ""));

    if (subscribe) {
      dds::DataReaderQos rq = dds::DATAREADER_QOS_DEFAULT;
      apply(rq, tq);
      // Received samples go to the dispatcher thread, which calls the handler.
      auto sink = [this](Msg&& m, Origin&& o) { dispatcher_.deliver(std::move(m), std::move(o)); };
      for (const auto& ps : subscribers_) {
        auto reader = std::make_unique<Reader<Idl, Msg>>(name, self_, &receive_faults_, sink, ps.partition,
                                                         config_.security.counters);
        reader->reader = ps.subscriber->create_datareader(e.topic, rq, reader.get(),
                                                          dds::StatusMask::data_available());
        if (!reader->reader) fail(std::string("reader of ") + name + partition_label(ps.partition));
        e.readers.push_back(std::move(reader));
      }
    }
    return e;
  }

  template <class Idl>
  void write(Endpoints& e, Idl sample) {
    // Shared: writes from several threads (and from inside callbacks) do not serialise.
    std::shared_lock<std::shared_mutex> lock(mutex_);
    if (!participant_ || !e.writer) return;
    if (!e.writer->write(&sample))
      throw std::runtime_error("fastdds: write on " + e.topic->get_name() + " failed");
  }

  TransportConfig config_;
  std::vector<std::string> addresses_;
  Dispatcher dispatcher_;
  ReceiveFaults receive_faults_;
  std::shared_mutex mutex_;
  dds::DomainParticipant* participant_ = nullptr;
  rtps::GuidPrefix_t self_;
  dds::Publisher* publisher_ = nullptr;
  std::vector<PartitionSubscriber> subscribers_;
  std::array<Endpoints, kWireMessageCount> endpoints_;  // by Wire<Msg>::index
};

}  // namespace

std::unique_ptr<Transport> make_fastdds_transport(const TransportConfig& config) {
  return std::make_unique<FastddsTransport>(config);
}

}  // namespace frame::transport
