// Cyclone DDS backend: one domain created with dds_create_domain(domain_id, xml) from
// cyclone_config_xml() (interfaces default to lo only), one participant, a writer and a
// reader a topic, a DCPSParticipant builtin reader for on_participant.
#include "transport/cyclone/cyclone_transport.hpp"

#include <array>
#include <atomic>
#include <cstdio>
#include <map>
#include <mutex>
#include <shared_mutex>
#include <stdexcept>
#include <type_traits>

#include <dds/dds.h>
#include <spdlog/spdlog.h>

#include "frame.h"
#include "transport/cyclone/take_all.hpp"
#include "transport/dispatcher.hpp"
#include "transport/net_util.hpp"
#include "transport/security.hpp"
#include "transport/topics.hpp"
#include "transport/wire.hpp"

namespace frame::transport {
namespace {

// Samples a dds_take: one loan a batch, on the listener thread's stack.
constexpr int kTakeBatch = 16;

// ---- plain messages <-> generated C types ------------------------------------------------
// Field by field by name (d.name <-> m.name) for every struct of transport/messages.hpp, so a
// field that the IDL lacks or spells differently does not compile. Outgoing samples borrow
// the message's buffers (nothing is copied before dds_write); a sequence of structs is built
// in a Borrowed, which lives until the write has returned.

struct Borrowed {
  std::vector<std::shared_ptr<void>> keep;
};

#define FRAME_DECLARE_C_MAP(Msg, Idl, ...)                    \
  void to_c(frame_idl_##Idl& d, const Msg& m, Borrowed& b); \
  void from_c(Msg& m, const frame_idl_##Idl& d);
FRAME_WIRE_STRUCTS(FRAME_DECLARE_C_MAP)
#undef FRAME_DECLARE_C_MAP

void to_c_field(char*& d, const std::string& s, Borrowed&) { d = const_cast<char*>(s.c_str()); }
template <class T, std::size_t N>
void to_c_field(T (&d)[N], const std::array<T, N>& s, Borrowed&) {
  for (std::size_t i = 0; i < N; ++i) d[i] = s[i];
}
template <class Seq, class T>
void to_c_field(Seq& d, const std::vector<T>& s, Borrowed& b) {
  using Elem = std::remove_pointer_t<decltype(d._buffer)>;
  d._maximum = d._length = static_cast<uint32_t>(s.size());
  d._release = false;
  if constexpr (std::is_same_v<Elem, T>) {
    d._buffer = const_cast<T*>(s.data());
  } else {
    auto v = std::make_shared<std::vector<Elem>>(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) to_c((*v)[i], s[i], b);
    d._buffer = v->data();
    b.keep.push_back(std::move(v));
  }
}
template <class T>
std::enable_if_t<std::is_arithmetic_v<T>> to_c_field(T& d, const T& s, Borrowed&) {
  d = s;
}

void from_c_field(std::string& m, const char* d) { m = d ? std::string(d) : std::string(); }
template <class T, std::size_t N>
void from_c_field(std::array<T, N>& m, const T (&d)[N]) {
  for (std::size_t i = 0; i < N; ++i) m[i] = d[i];
}
template <class T, class Seq>
void from_c_field(std::vector<T>& m, const Seq& s) {
  m.clear();
  if (!s._length) return;
  if constexpr (is_wire_struct_v<T>) {
    m.resize(s._length);
    for (uint32_t i = 0; i < s._length; ++i) from_c(m[i], s._buffer[i]);
  } else {
    m.assign(s._buffer, s._buffer + s._length);
  }
}
template <class T>
std::enable_if_t<std::is_arithmetic_v<T>> from_c_field(T& m, const T& d) {
  m = d;
}

#define FRAME_TO_C_FIELD(type, name, init) to_c_field(d.name, m.name, b);
#define FRAME_FROM_C_FIELD(type, name, init) from_c_field(m.name, d.name);
#define FRAME_DEFINE_C_MAP(Msg, Idl, ...)                                                                   \
  void to_c(frame_idl_##Idl& d, const Msg& m, [[maybe_unused]] Borrowed& b) { FRAME_FIELDS_##Msg(FRAME_TO_C_FIELD) } \
  void from_c(Msg& m, const frame_idl_##Idl& d) { FRAME_FIELDS_##Msg(FRAME_FROM_C_FIELD) }
FRAME_WIRE_STRUCTS(FRAME_DEFINE_C_MAP)
#undef FRAME_DEFINE_C_MAP
#undef FRAME_TO_C_FIELD
#undef FRAME_FROM_C_FIELD

// The generated C type of each message (frame_idl_<IDL struct>) and its topic descriptor.
template <class Msg>
struct COf;
#define FRAME_DEFINE_C_OF(Msg, Idl, ...)                                     \
  template <>                                                                \
  struct COf<Msg> {                                                          \
    using type = frame_idl_##Idl;                                            \
    static const dds_topic_descriptor_t* desc() { return &frame_idl_##Idl##_desc; } \
  };
FRAME_WIRE_MESSAGES(FRAME_DEFINE_C_OF)
#undef FRAME_DEFINE_C_OF

std::string guid_string(const dds_guid_t& g) {
  char buf[33];
  for (int i = 0; i < 16; ++i) std::snprintf(buf + 2 * i, 3, "%02x", g.v[i]);
  return std::string(buf, 32);
}

// ---- domains: one a domain id in a process, shared by the transports on it ------------------

struct DomainRef {
  dds_entity_t handle = 0;
  int users = 0;
  std::string xml;
};
std::mutex g_domains_mutex;
std::map<int, DomainRef>& domains() {
  static auto* m = new std::map<int, DomainRef>();
  return *m;
}

void acquire_domain(int id, const std::string& xml) {
  std::lock_guard<std::mutex> lock(g_domains_mutex);
  DomainRef& d = domains()[id];
  if (d.users == 0) {
    const dds_entity_t h = dds_create_domain(static_cast<dds_domainid_t>(id), xml.c_str());
    if (h < 0) {
      domains().erase(id);
      throw std::runtime_error(std::string("cyclonedds: dds_create_domain failed: ") +
                               dds_strretcode(h));
    }
    d.handle = h;
    d.xml = xml;
  } else if (d.xml != xml) {
    throw std::invalid_argument("cyclonedds: domain " + std::to_string(id) +
                                " already exists in this process with another configuration");
  }
  ++d.users;
}

void release_domain(int id) {
  std::lock_guard<std::mutex> lock(g_domains_mutex);
  auto it = domains().find(id);
  if (it == domains().end()) return;
  if (--it->second.users == 0) {
    dds_delete(it->second.handle);
    domains().erase(it);
  }
}

// ---- QoS -------------------------------------------------------------------------------------

dds_qos_t* make_qos(const TopicQos& t) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, t.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                       DDS_SECS(kWriterMaxBlockingS));
  dds_qset_durability(q, t.transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  if (t.keep_all) {
    dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
    dds_qset_resource_limits(q, t.max_samples, DDS_LENGTH_UNLIMITED, t.max_samples);
  } else {
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, t.depth);
  }
  // DDS delivers a participant's own samples to its readers: not wanted here.
  dds_qset_ignorelocal(q, DDS_IGNORELOCAL_PARTICIPANT);
  return q;
}

class CycloneTransport;

struct ReaderCtx {
  CycloneTransport* self = nullptr;
  void (*take)(CycloneTransport*, dds_entity_t, const std::string&) = nullptr;
  std::string partition;  // secured: samples must name it as their publisher; "" = none
};

class CycloneTransport final : public Transport {
 public:
  explicit CycloneTransport(const TransportConfig& config)
      : config_(config), xml_(cyclone_config_xml(config)), dispatcher_("cyclonedds") {
    check_security(config_);
  }
  ~CycloneTransport() override { stop(); }

  std::string backend() const override { return "cyclonedds"; }

  void start(const Handlers& handlers) override {
    std::unique_lock<std::shared_mutex> lock(mutex_);
    if (participant_ > 0) return;
    dispatcher_.start(handlers);
    acquire_domain(config_.domain_id, xml_);
    participant_ = create_participant();
    if (participant_ < 0) {
      const dds_return_t rc = participant_;
      participant_ = 0;
      release_domain(config_.domain_id);
      dispatcher_.stop();
      throw std::runtime_error(std::string("cyclonedds: dds_create_participant: ") + dds_strretcode(rc));
    }
    dds_guid_t g;
    if (dds_get_guid(participant_, &g) == DDS_RETCODE_OK) self_guid_ = guid_string(g);

    try {
      create_publisher_subscribers();
      for_each_message([this](auto tag) {
        using Msg = typename decltype(tag)::type;
        endpoints_[Wire<Msg>::index] = make_endpoints(COf<Msg>::desc(), Wire<Msg>::topic, Wire<Msg>::qos(config_),
                                                      &take<Msg>, Wire<Msg>::subscribed(config_));
      });

      // Remote participants: the DCPSParticipant builtin topic (includes existing ones).
      builtin_ctx_ = std::make_unique<ReaderCtx>(ReaderCtx{this, &take_participants, {}});
      dds_listener_t* l = dds_create_listener(builtin_ctx_.get());
      dds_lset_data_available(l, &on_data);
      participants_reader_ = dds_create_reader(participant_, DDS_BUILTIN_TOPIC_DCPSPARTICIPANT, nullptr, l);
      dds_delete_listener(l);
      if (participants_reader_ < 0) fail("DCPSParticipant reader", participants_reader_);
    } catch (...) {
      teardown();
      lock.unlock();
      dispatcher_.stop();
      throw;
    }
  }

  void stop() override {
    // First the handlers' thread (a handler may be inside publish(), which needs mutex_).
    dispatcher_.stop();
    std::unique_lock<std::shared_mutex> lock(mutex_);
    teardown();
  }

#define FRAME_OVERRIDE_PUBLISH(Msg, ...) \
  void publish(const Msg& m) override { send(m); }
  FRAME_WIRE_MESSAGES(FRAME_OVERRIDE_PUBLISH)
#undef FRAME_OVERRIDE_PUBLISH

  TransportCounters counters() const override {
    TransportCounters c;
    c.handler_faults = dispatcher_.handler_faults();
    c.dropped = dispatcher_.dropped();
    c.receive_faults = receive_faults_.load();
    return c;
  }

 private:
  struct Endpoints {
    dds_entity_t topic = 0, writer = 0;
    std::vector<dds_entity_t> readers;             // one a subscriber (partition)
    std::vector<std::unique_ptr<ReaderCtx>> ctxs;  // their listeners' arguments
  };
  struct PartitionSubscriber {
    dds_entity_t subscriber = 0;
    std::string partition;  // "" = unsecured, no partition
  };

  // Secured: the builtin plugins' properties on this participant's QoS (not in the
  // domain's XML, which all transports of a domain in one process share: each may hold
  // another robot's identity).
  dds_entity_t create_participant() {
    const auto domain = static_cast<dds_domainid_t>(config_.domain_id);
    if (!config_.security.enabled) return dds_create_participant(domain, nullptr, nullptr);
    dds_qos_t* q = dds_create_qos();
    for (const auto& [name, value] : cyclone_security_properties(config_.security))
      dds_qset_prop(q, name.c_str(), value.c_str());
    const dds_entity_t p = dds_create_participant(domain, q, nullptr);
    dds_delete_qos(q);
    return p;
  }

  // Secured: writers in the own robot's partition, a subscriber a swarm robot.
  // Unsecured: the participant's default publisher and subscriber (no partition).
  void create_publisher_subscribers() {
    if (!config_.security.enabled) {
      publisher_ = participant_;
      subscribers_.push_back({participant_, std::string()});
      return;
    }
    dds_qos_t* q = dds_create_qos();
    const char* own[] = {config_.robot_id.c_str()};
    dds_qset_partition(q, 1, own);
    publisher_ = dds_create_publisher(participant_, q, nullptr);
    dds_delete_qos(q);
    if (publisher_ < 0) fail("publisher in partition " + config_.robot_id, publisher_);
    for (const auto& robot : reader_partitions(config_)) {
      dds_qos_t* sq = dds_create_qos();
      const char* part[] = {robot.c_str()};
      dds_qset_partition(sq, 1, part);
      const dds_entity_t sub = dds_create_subscriber(participant_, sq, nullptr);
      dds_delete_qos(sq);
      if (sub < 0) fail("subscriber of partition " + robot, sub);
      subscribers_.push_back({sub, robot});
    }
  }

  [[noreturn]] static void fail(const std::string& what, dds_return_t rc) {
    throw std::runtime_error("cyclonedds: cannot create " + what + ": " + dds_strretcode(rc));
  }

  Endpoints make_endpoints(const dds_topic_descriptor_t* desc, const char* name, const TopicQos& tq,
                           void (*taker)(CycloneTransport*, dds_entity_t, const std::string&),
                           bool subscribe) {
    Endpoints e;
    e.topic = dds_create_topic(participant_, desc, name, nullptr, nullptr);
    if (e.topic < 0) fail(std::string("topic ") + name, e.topic);
    dds_qos_t* q = make_qos(tq);
    // Secured: refused when the permissions do not allow this robot's partition.
    e.writer = dds_create_writer(publisher_, e.topic, q, nullptr);
    if (e.writer < 0) {
      dds_delete_qos(q);
      fail(std::string("writer of ") + name +
               (config_.security.enabled ? " in partition " + config_.robot_id : std::string()),
           e.writer);
    }
    if (subscribe) {
      for (const auto& ps : subscribers_) {
        e.ctxs.push_back(std::make_unique<ReaderCtx>(ReaderCtx{this, taker, ps.partition}));
        dds_listener_t* l = dds_create_listener(e.ctxs.back().get());
        dds_lset_data_available(l, &on_data);
        const dds_entity_t r = dds_create_reader(ps.subscriber, e.topic, q, l);
        dds_delete_listener(l);
        if (r < 0) {
          dds_delete_qos(q);
          fail(std::string("reader of ") + name +
                   (ps.partition.empty() ? std::string() : " in partition " + ps.partition),
               r);
        }
        e.readers.push_back(r);
      }
    }
    dds_delete_qos(q);
    return e;
  }

  template <class Msg>
  void send(const Msg& m) {
    typename COf<Msg>::type d{};
    Borrowed borrowed;
    to_c(d, m, borrowed);
    write(endpoints_[Wire<Msg>::index], &d);
  }

  void write(const Endpoints& e, const void* sample) {
    std::shared_lock<std::shared_mutex> lock(mutex_);
    if (participant_ <= 0 || e.writer <= 0) return;
    const dds_return_t rc = dds_write(e.writer, sample);
    if (rc != DDS_RETCODE_OK)
      throw std::runtime_error(std::string("cyclonedds: dds_write failed: ") + dds_strretcode(rc));
  }

  void teardown() {
    if (participant_ <= 0) return;
    // Deleting the participant deletes its readers; their listeners are gone afterwards.
    dds_delete(participant_);
    participant_ = 0;
    publisher_ = 0;
    subscribers_.clear();
    release_domain(config_.domain_id);
    for (auto& e : endpoints_) e = Endpoints{};
    participants_reader_ = 0;
    builtin_ctx_.reset();
    known_.clear();
    std::lock_guard<std::mutex> lock(origins_mutex_);
    origins_.clear();
  }

  static void on_data(dds_entity_t reader, void* arg) {
    auto* ctx = static_cast<ReaderCtx*>(arg);
    ctx->take(ctx->self, reader, ctx->partition);
  }

  // Runs on a Cyclone receive thread: nothing may escape it (the C library cannot unwind
  // an exception; it would end the process). A sample that throws while being mapped is
  // counted and dropped; the loan is returned whatever happens.
  template <class Msg>
  static void take(CycloneTransport* self, dds_entity_t reader, const std::string& partition) {
    take_all<kTakeBatch>(
        reader,
        [&](const void* sample, const dds_sample_info_t& info) {
          if (!info.valid_data) return;
          Msg m;
          from_c(m, *static_cast<const typename COf<Msg>::type*>(sample));
          if (publisher_matches_partition(m, partition, self->config_.security.counters.get()))
            self->dispatcher_.deliver(std::move(m), self->origin_of(reader, info.publication_handle));
        },
        [self](const char* what) { self->receive_fault(what); });
  }

  void receive_fault(const char* what) noexcept {
    const uint64_t n = ++receive_faults_;
    try {
      if (log_this_one(n))
        spdlog::error("cyclonedds: a sample could not be mapped ({}): dropped (receive fault {})", what, n);
    } catch (...) {
    }
  }

  // The participant of the writer of a sample, formatted as on_participant formats the
  // DCPSParticipant key: the same string for the same remote participant. Looked up once
  // a writer (instance handles are not reused), "" if the writer is not matched any more.
  Origin origin_of(dds_entity_t reader, dds_instance_handle_t publication) {
    // Writers remembered; beyond this many the cache starts again (writers come and go).
    constexpr std::size_t kMaxCachedWriters = 4096;
    {
      std::lock_guard<std::mutex> lock(origins_mutex_);
      auto it = origins_.find(publication);
      if (it != origins_.end()) return Origin{it->second};
    }
    dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, publication);
    if (!ep) return Origin{};
    const std::string id = guid_string(ep->participant_key);
    dds_builtintopic_free_endpoint(ep);
    std::lock_guard<std::mutex> lock(origins_mutex_);
    if (origins_.size() >= kMaxCachedWriters) origins_.clear();
    origins_[publication] = id;
    return Origin{id};
  }

  static void take_participants(CycloneTransport* self, dds_entity_t reader, const std::string&) {
    take_all<kTakeBatch>(
        reader,
        [self](const void* sample, const dds_sample_info_t& info) {
          const auto* p = static_cast<const dds_builtintopic_participant_t*>(sample);
          std::string id;
          bool alive = false;
          {
            std::lock_guard<std::mutex> lock(self->known_mutex_);
            if (info.valid_data && info.instance_state == DDS_IST_ALIVE) {
              id = guid_string(p->key);
              if (id == self->self_guid_ || self->known_.count(info.instance_handle)) return;
              self->known_[info.instance_handle] = id;
              alive = true;
            } else if (info.instance_state != DDS_IST_ALIVE) {
              auto it = self->known_.find(info.instance_handle);
              if (it == self->known_.end()) return;
              id = it->second;
              self->known_.erase(it);
            } else {
              return;
            }
          }
          self->dispatcher_.participant(id, alive);
        },
        [self](const char*) { self->receive_fault("participant discovery: could not queue the event"); });
  }


  TransportConfig config_;
  std::string xml_;
  Dispatcher dispatcher_;
  std::shared_mutex mutex_;
  dds_entity_t participant_ = 0;
  dds_entity_t publisher_ = 0;
  std::vector<PartitionSubscriber> subscribers_;
  std::string self_guid_;
  std::array<Endpoints, kWireMessageCount> endpoints_;  // by Wire<Msg>::index
  dds_entity_t participants_reader_ = 0;
  std::unique_ptr<ReaderCtx> builtin_ctx_;
  std::mutex known_mutex_;
  std::map<dds_instance_handle_t, std::string> known_;
  std::atomic<uint64_t> receive_faults_{0};
  std::mutex origins_mutex_;
  std::map<dds_instance_handle_t, std::string> origins_;
};

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

}  // namespace

std::string cyclone_config_xml(const TransportConfig& config) {
  const std::vector<std::string> names =
      config.interfaces.empty() ? std::vector<std::string>{"lo"} : config.interfaces;
  interface_addresses(names);  // throws on an unknown interface
  std::string x = "<CycloneDDS><Domain Id=\"any\"><General><Interfaces>";
  for (const auto& n : names) {
    const bool loop = loopback_only({n});
    const bool literal = n.find('.') != std::string::npos;
    x += "<NetworkInterface ";
    x += literal ? "address=\"" : "name=\"";
    x += xml_escape(n) + "\"";
    // lo has no MULTICAST flag on Linux, but multicast over it works when asked for.
    if (loop) x += " multicast=\"true\"";
    x += "/>";
  }
  x += "</Interfaces><AllowMulticast>true</AllowMulticast>";
  // Loopback has a 64 kB MTU: large datagrams, fewer of them (default: 14720 B).
  if (loopback_only(names)) x += "<MaxMessageSize>65000B</MaxMessageSize>";
  // Participant settings (transport/topics.hpp), the same as Fast DDS's.
  x += "</General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
       "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>";
  x += "<LeaseDuration>" + std::to_string(kDiscoveryLeaseS) + "s</LeaseDuration>";
  x += "<SPDPInterval>" + std::to_string(kDiscoveryAnnouncementS) + "s</SPDPInterval>";
  x += std::string("<SPDPMulticastAddress>") + kDiscoveryMulticastAddress + "</SPDPMulticastAddress>";
  x += "<Ports><Base>" + std::to_string(kRtpsPortBase) + "</Base><DomainGain>" + std::to_string(kRtpsDomainGain) +
       "</DomainGain></Ports>";
  if (!config.peers.empty()) {
    x += "<Peers>";
    for (const auto& p : config.peers) {
      parse_host_port(p);
      x += "<Peer address=\"" + xml_escape(p) + "\"/>";
    }
    x += "</Peers>";
  }
  const std::string buffer = std::to_string(kSocketBufferBytes) + "B";
  x += "</Discovery><Internal><HeartbeatInterval>" + std::to_string(kHeartbeatPeriodMs) + "ms</HeartbeatInterval>";
  x += "<SocketReceiveBufferSize min=\"default\" max=\"" + buffer + "\"/>";
  x += "<SocketSendBufferSize min=\"default\" max=\"" + buffer + "\"/>";
  x += "</Internal>";
  if (!config.shared_memory) x += "<SharedMemory><Enable>false</Enable></SharedMemory>";
  x += "</Domain></CycloneDDS>";
  return x;
}

std::unique_ptr<Transport> make_cyclone_transport(const TransportConfig& config) {
  return std::make_unique<CycloneTransport>(config);
}

}  // namespace frame::transport
