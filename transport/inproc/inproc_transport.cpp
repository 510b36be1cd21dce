#include "transport/inproc/inproc_transport.hpp"

#include "transport/dispatcher.hpp"
#include "transport/topics.hpp"
#include "transport/wire.hpp"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <map>
#include <mutex>
#include <thread>
#include <tuple>
#include <utility>

namespace frame::transport {
namespace {

class InprocTransport;

// One bus a domain id. Buses are never destroyed (no static-destruction order issues).
struct Bus {
  std::mutex mutex;
  std::vector<InprocTransport*> members;
};

Bus& bus_for(int domain_id) {
  static std::mutex registry_mutex;
  static auto* registry = new std::map<int, Bus*>();
  std::lock_guard<std::mutex> lock(registry_mutex);
  Bus*& bus = (*registry)[domain_id];
  if (!bus) bus = new Bus();
  return *bus;
}

std::atomic<uint64_t> g_next_participant{1};

class InprocTransport final : public Transport {
 public:
  explicit InprocTransport(const TransportConfig& config)
      : config_(config),
        id_("inproc:" + std::to_string(config.domain_id) + ":" +
            std::to_string(g_next_participant.fetch_add(1))),
        dispatcher_("inproc") {}

  ~InprocTransport() override { stop(); }

  std::string backend() const override { return "inproc"; }

  void start(const Handlers& handlers) override {
    if (started_) return;
    dispatcher_.start(handlers);
    bus_ = &bus_for(config_.domain_id);
    std::lock_guard<std::mutex> lock(bus_->mutex);
    for (InprocTransport* other : bus_->members) {
      // Discovery first, then the other's transient-local history (as DDS does).
      dispatcher_.participant(other->id_, true);
      other->replay_history_to(*this);
      other->dispatcher_.participant(id_, true);
    }
    bus_->members.push_back(this);
    started_ = true;
  }

  void stop() override {
    if (!started_) return;
    {
      std::lock_guard<std::mutex> lock(bus_->mutex);
      auto& m = bus_->members;
      m.erase(std::remove(m.begin(), m.end(), this), m.end());
      for (InprocTransport* other : m) other->dispatcher_.participant(id_, false);
      // The writer's history dies with it (transient-local, not transient).
      std::lock_guard<std::mutex> hlock(history_mutex_);
      history_.clear();
      instances_.clear();
    }
    dispatcher_.stop();
    started_ = false;
  }

  TransportCounters counters() const override {
    TransportCounters c;
    c.handler_faults = dispatcher_.handler_faults();
    c.dropped = dispatcher_.dropped();
    return c;
  }

#define FRAME_OVERRIDE_PUBLISH(Msg, ...) \
  void publish(const Msg& m) override { send(m); }
  FRAME_WIRE_MESSAGES(FRAME_OVERRIDE_PUBLISH)
#undef FRAME_OVERRIDE_PUBLISH

 private:
  // Every message as DDS would carry it with its QoS (Wire<Msg>): delivered to the other
  // members that subscribe to it and, on a transient-local topic, kept for late joiners,
  // the last `depth` samples an instance (the IDL's @key fields).
  template <class Msg>
  void send(const Msg& m) {
    if (!started_) return;
    auto sample = std::make_shared<const Msg>(m);
    std::lock_guard<std::mutex> lock(bus_->mutex);
    const TopicQos qos = Wire<Msg>::qos(config_);
    if (qos.transient_local) {
      std::lock_guard<std::mutex> hlock(history_mutex_);
      const uint64_t seq = next_seq_++;
      auto& seqs = instances_[{Wire<Msg>::index, Wire<Msg>::key(m)}];
      seqs.push_back(seq);
      history_[seq] = [this, sample](InprocTransport& to) { to.deliver(*sample, id_); };
      while (seqs.size() > static_cast<std::size_t>(std::max(1, qos.depth))) {
        history_.erase(seqs.front());
        seqs.pop_front();
      }
    }
    broadcast([this, sample](InprocTransport& t) { t.deliver(*sample, id_); });
  }

  // Caller holds bus_->mutex.
  template <class F>
  void broadcast(F&& f) {
    for (InprocTransport* other : bus_->members)
      if (other != this) f(*other);
  }

  // Caller holds bus_->mutex; `to` is starting.
  void replay_history_to(InprocTransport& to) {
    std::lock_guard<std::mutex> hlock(history_mutex_);
    for (const auto& [seq, replay] : history_) replay(to);
  }

  // A copy of the sample goes to the delivery thread (Dispatcher::deliver, as in the DDS
  // backends): handlers get a const reference to their own copy. `from` is the publisher's id.
  // Dropped here when this transport does not subscribe to the topic (as DDS does).
  template <class Msg>
  void deliver(const Msg& m, const std::string& from) {
    if (Wire<Msg>::subscribed(config_)) dispatcher_.deliver(Msg(m), Origin{from});
  }

  TransportConfig config_;
  std::string id_;
  Bus* bus_ = nullptr;
  std::atomic<bool> started_{false};

  Dispatcher dispatcher_;

  std::mutex history_mutex_;
  uint64_t next_seq_ = 0;
  // Transient-local samples by sequence number (replay order), and the sequence numbers of
  // each instance (message index, key), oldest first.
  std::map<uint64_t, std::function<void(InprocTransport&)>> history_;
  std::map<std::pair<std::size_t, std::string>, std::deque<uint64_t>> instances_;
};

}  // namespace

std::unique_ptr<Transport> make_inproc_transport(const TransportConfig& config) {
  return std::make_unique<InprocTransport>(config);
}

}  // namespace frame::transport
