#include "transport/inproc/inproc_transport.hpp"

#include "transport/dispatcher.hpp"

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <deque>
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
        depth_(static_cast<std::size_t>(std::max(1, config.history_depth))),
        id_("inproc:" + std::to_string(config.domain_id) + ":" +
            std::to_string(g_next_participant.fetch_add(1))),
        dispatcher_("inproc") {}

  ~InprocTransport() override { stop(); }

  std::string backend() const override { return "inproc"; }

  void start(const Handlers& handlers) override {
    if (started_) return;
    handlers_ = handlers;
    dispatcher_.start();
    bus_ = &bus_for(config_.domain_id);
    std::lock_guard<std::mutex> lock(bus_->mutex);
    for (InprocTransport* other : bus_->members) {
      // Discovery first, then the other's transient-local history (as DDS does).
      const std::string other_id = other->id_;
      dispatcher_.post("on_participant", 0, [this, other_id] {
        if (handlers_.on_participant) handlers_.on_participant(other_id, true);
      });
      other->replay_history_to(*this);
      const std::string my_id = id_;
      other->dispatcher_.post("on_participant", 0, [other, my_id] {
        if (other->handlers_.on_participant) other->handlers_.on_participant(my_id, true);
      });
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
      const std::string my_id = id_;
      for (InprocTransport* other : m) {
        other->dispatcher_.post("on_participant", 0, [other, my_id] {
          if (other->handlers_.on_participant) other->handlers_.on_participant(my_id, false);
        });
      }
      // The writer's history dies with it (transient-local, not transient).
      std::lock_guard<std::mutex> hlock(history_mutex_);
      descriptor_history_.clear();
      descriptor_seqs_.clear();
      merge_history_.clear();
    }
    dispatcher_.stop();
    started_ = false;
  }

  void publish(const DescriptorBatch& m) override {
    if (!started_) return;
    auto sample = std::make_shared<const DescriptorBatch>(m);
    std::lock_guard<std::mutex> lock(bus_->mutex);
    {
      std::lock_guard<std::mutex> hlock(history_mutex_);
      const uint64_t seq = next_seq_++;
      auto key = std::make_pair(m.robot_id, m.batch);
      auto& seqs = descriptor_seqs_[key];
      seqs.push_back(seq);
      descriptor_history_[seq] = sample;
      while (seqs.size() > depth_) {
        descriptor_history_.erase(seqs.front());
        seqs.pop_front();
      }
    }
    broadcast([this, sample](InprocTransport& t) { t.deliver(*sample, id_); });
  }

  TransportCounters counters() const override {
    TransportCounters c;
    c.handler_faults = dispatcher_.handler_faults();
    c.dropped = dispatcher_.dropped();
    return c;
  }

  void publish(const Status& m) override { send(m); }
  void publish(const SubmapRequest& m) override { send(m); }
  void publish(const SubmapChunk& m) override { send(m); }

  void publish(const MergeResultMsg& m) override {
    if (!started_) return;
    auto sample = std::make_shared<const MergeResultMsg>(m);
    std::lock_guard<std::mutex> lock(bus_->mutex);
    {
      std::lock_guard<std::mutex> hlock(history_mutex_);
      auto key = std::make_pair(m.robot_id, m.peer_id);
      auto it = std::find_if(merge_history_.begin(), merge_history_.end(),
                             [&](const auto& s) { return s.first == key; });
      if (it != merge_history_.end()) merge_history_.erase(it);  // keep-last 1, a pair
      merge_history_.emplace_back(key, sample);
    }
    broadcast([this, sample](InprocTransport& t) { t.deliver(*sample, id_); });
  }

  void publish(const KeyframeMsg& m) override {
    if (!started_) return;
    auto sample = std::make_shared<const KeyframeMsg>(m);
    std::lock_guard<std::mutex> lock(bus_->mutex);
    broadcast([this, sample](InprocTransport& t) {
      if (t.config_.subscribe_keyframes) t.deliver(*sample, id_);
    });
  }

 private:
  template <class Msg>
  void send(const Msg& m) {
    if (!started_) return;
    auto sample = std::make_shared<const Msg>(m);
    std::lock_guard<std::mutex> lock(bus_->mutex);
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
    for (const auto& [seq, sample] : descriptor_history_) to.deliver(*sample, id_);
    for (const auto& [key, sample] : merge_history_) to.deliver(*sample, id_);
  }

  // Copies of the sample go to the delivery thread: handlers get a const reference to their
  // own copy. `from` is the publishing transport's id.
  template <class Msg>
  void deliver_to(const char* what, const Msg& m, const std::string& from,
                  std::function<void(const Msg&, const Origin&)> Handlers::*handler) {
    dispatcher_.post(what, payload_bytes(m), [this, handler, m, o = Origin{from}] {
      if (handlers_.*handler) (handlers_.*handler)(m, o);
    });
  }
  void deliver(const DescriptorBatch& m, const std::string& from) { deliver_to("on_descriptors", m, from, &Handlers::on_descriptors); }
  void deliver(const Status& m, const std::string& from) { deliver_to("on_status", m, from, &Handlers::on_status); }
  void deliver(const SubmapRequest& m, const std::string& from) { deliver_to("on_submap_request", m, from, &Handlers::on_submap_request); }
  void deliver(const SubmapChunk& m, const std::string& from) { deliver_to("on_submap_chunk", m, from, &Handlers::on_submap_chunk); }
  void deliver(const MergeResultMsg& m, const std::string& from) { deliver_to("on_merge_result", m, from, &Handlers::on_merge_result); }
  void deliver(const KeyframeMsg& m, const std::string& from) { deliver_to("on_keyframe", m, from, &Handlers::on_keyframe); }

  TransportConfig config_;
  std::size_t depth_;
  std::string id_;
  Handlers handlers_;
  Bus* bus_ = nullptr;
  std::atomic<bool> started_{false};

  Dispatcher dispatcher_;

  std::mutex history_mutex_;
  uint64_t next_seq_ = 0;
  std::map<uint64_t, std::shared_ptr<const DescriptorBatch>> descriptor_history_;
  std::map<std::pair<std::string, uint32_t>, std::deque<uint64_t>> descriptor_seqs_;
  std::vector<std::pair<std::pair<std::string, std::string>, std::shared_ptr<const MergeResultMsg>>>
      merge_history_;
};

}  // namespace

std::unique_ptr<Transport> make_inproc_transport(const TransportConfig& config) {
  return std::make_unique<InprocTransport>(config);
}

}  // namespace frame::transport
