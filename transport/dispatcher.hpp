// A transport's delivery thread: backends hand received messages to it, it calls the user's
// handlers in arrival order. Handlers thus never run on a DDS receive thread, so they may
// publish (even large, blocking writes) without stalling the acknowledgements that the
// receive thread has to process.
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>

namespace frame::transport {

class Dispatcher {
 public:
  Dispatcher() = default;
  Dispatcher(const Dispatcher&) = delete;
  Dispatcher& operator=(const Dispatcher&) = delete;
  ~Dispatcher() { stop(); }

  void start() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (thread_.joinable()) return;
    quit_ = false;
    thread_ = std::thread([this] { run(); });
  }

  // Drops what is still queued. Called from a handler, it does not wait for itself.
  void stop() {
    std::thread t;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_ = true;
      queue_.clear();
      t = std::move(thread_);
    }
    cv_.notify_all();
    if (t.joinable()) {
      if (t.get_id() == std::this_thread::get_id()) t.detach();
      else t.join();
    }
  }

  void post(std::function<void()> job) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (quit_ || !thread_.joinable()) return;
      queue_.push_back(std::move(job));
    }
    cv_.notify_one();
  }

 private:
  void run() {
    for (;;) {
      std::function<void()> job;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [this] { return quit_ || !queue_.empty(); });
        if (quit_) return;
        job = std::move(queue_.front());
        queue_.pop_front();
      }
      job();
    }
  }

  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> queue_;
  bool quit_ = true;
  std::thread thread_;
};

}  // namespace frame::transport
