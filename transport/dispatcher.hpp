// A transport's delivery thread: backends hand received messages to it (deliver(), the one
// way a message reaches its handler, the same in every backend), it calls the user's
// handlers in arrival order. Handlers thus never run on a DDS receive thread, so they may
// publish (even large, blocking writes) without stalling the acknowledgements that the
// receive thread has to process.
// A job that throws is logged and counted and the thread goes on with the next one: one
// defective handler or one message that trips it does not end the daemon. The queue is
// bounded (jobs and bytes): when the handlers cannot keep up, a new message is dropped and
// counted instead of growing memory without limit.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <type_traits>
#include <utility>

#include <spdlog/spdlog.h>

#include "transport/transport.hpp"
#include "transport/wire.hpp"

namespace frame::transport {

// Jobs queued for the handlers. A late joiner receives every robot's transient-local
// descriptor history at once: 10 robots x history of 500 batches is 5000 samples; twice
// that leaves room for the other topics. Beyond it the handlers are not keeping up.
constexpr std::size_t kMaxQueuedJobs = 10000;
// Bytes of queued message payload: a 10-robot history replay is ~30 MB (5000 batches of
// 10 keyframes x 1.3 kB, plus spheres); 256 MiB is 8x that and ~80 keyframe scans of 3 MB,
// yet a flood cannot take more of the daemon's memory than this.
constexpr std::size_t kMaxQueuedBytes = std::size_t{256} << 20;

// Logs the 1st to 10th event, then the 16th, 32nd, 64th, ...: a flood of faults is seen
// in the log without filling it.
inline bool log_this_one(uint64_t n) { return n <= 10 || (n & (n - 1)) == 0; }

class Dispatcher {
 public:
  // `name` prefixes the log lines ("fastdds", "cyclonedds", "inproc").
  explicit Dispatcher(std::string name = "transport") : name_(std::move(name)) {}
  Dispatcher(const Dispatcher&) = delete;
  Dispatcher& operator=(const Dispatcher&) = delete;
  ~Dispatcher() { stop(); }

  // `handlers` are kept until the next start(); the thread calls them, nothing else does.
  void start(Handlers handlers) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (thread_.joinable()) return;
    handlers_ = std::move(handlers);
    quit_ = false;
    thread_ = std::thread([this] { run(); });
  }
  void start() { start(Handlers{}); }

  // Queues `m` for its handler (Wire<Msg>::handler; none set: dropped when its turn comes).
  // Returns what post() returns. Never throws.
  template <class Msg>
  bool deliver(Msg&& m, Origin&& o) noexcept {
    using M = std::decay_t<Msg>;
    try {
      const std::size_t bytes = payload_bytes(m);
      return post(Wire<M>::handler_name, bytes, [this, m = std::forward<Msg>(m), o = std::move(o)] {
        const auto& handler = handlers_.*Wire<M>::handler;
        if (handler) handler(m, o);
      });
    } catch (...) {
      // Only copying the message into the job can throw (bad_alloc): it is lost.
      ++dropped_;
      return false;
    }
  }
  // Queues the news of a remote participant (Handlers::on_participant). Never throws.
  bool participant(std::string id, bool alive) noexcept {
    try {
      return post("on_participant", 0, [this, id = std::move(id), alive] {
        if (handlers_.on_participant) handlers_.on_participant(id, alive);
      });
    } catch (...) {
      ++dropped_;
      return false;
    }
  }

  // Drops what is still queued. Called from a handler, it does not wait for itself.
  void stop() {
    std::thread t;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_ = true;
      queue_.clear();
      queued_bytes_ = 0;
      t = std::move(thread_);
    }
    cv_.notify_all();
    if (t.joinable()) {
      if (t.get_id() == std::this_thread::get_id()) t.detach();
      else t.join();
    }
  }

  // Queues `job` (`what` names it in log lines, `bytes` is what it holds). Returns false
  // when it was not queued: stopped, or the queue is full (then it is counted as dropped).
  // Never throws.
  bool post(const char* what, std::size_t bytes, std::function<void()> job) noexcept {
    uint64_t dropped = 0;
    try {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (quit_ || !thread_.joinable()) return false;
        if (queue_.size() < kMaxQueuedJobs && queued_bytes_ + bytes <= kMaxQueuedBytes) {
          queue_.push_back(Job{std::move(job), bytes, what});
          queued_bytes_ += bytes;
          dropped = 0;
        } else {
          dropped = ++dropped_;
        }
      }
      if (!dropped) {
        cv_.notify_one();
        return true;
      }
      if (log_this_one(dropped))
        spdlog::warn("{}: delivery queue full ({} jobs, {} MiB max): {} dropped ({} dropped so far)", name_,
                     kMaxQueuedJobs, kMaxQueuedBytes >> 20, what, dropped);
    } catch (...) {
      // Only a failed allocation of the queue itself can land here: the job is lost.
      ++dropped_;
    }
    return false;
  }
  bool post(std::function<void()> job) noexcept { return post("job", 0, std::move(job)); }

  uint64_t handler_faults() const { return faults_.load(); }
  uint64_t dropped() const { return dropped_.load(); }

 private:
  struct Job {
    std::function<void()> fn;
    std::size_t bytes = 0;
    const char* what = "";
  };

  void run() {
    for (;;) {
      Job job;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [this] { return quit_ || !queue_.empty(); });
        if (quit_) return;
        job = std::move(queue_.front());
        queue_.pop_front();
        queued_bytes_ -= job.bytes;
      }
      try {
        job.fn();
      } catch (const std::exception& e) {
        fault(job.what, e.what());
      } catch (...) {
        fault(job.what, "an exception that is not a std::exception");
      }
    }
  }

  void fault(const char* what, const char* message) noexcept {
    const uint64_t n = ++faults_;
    try {
      if (log_this_one(n))
        spdlog::error("{}: handler {} threw: {} (handler fault {}; delivery goes on)", name_, what, message, n);
    } catch (...) {
    }
  }

  std::string name_;
  Handlers handlers_;  // written by start() before the thread runs, read by the thread only
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Job> queue_;
  std::size_t queued_bytes_ = 0;
  bool quit_ = true;
  std::thread thread_;
  std::atomic<uint64_t> faults_{0};
  std::atomic<uint64_t> dropped_{0};
};

}  // namespace frame::transport
