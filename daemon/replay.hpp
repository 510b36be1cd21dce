// The replay input: plays a sequence directory into a Daemon at a fixed rate, as if the
// robot were exploring live (scan k is added at t0 + k / rate_hz). Its own thread; stop()
// interrupts the wait between scans at once. After a restart it resumes after the keyframes
// the daemon restored from its state_dir snapshot (keyframe k of the range is own keyframe k).
#pragma once

#include "config/config.hpp"
#include "daemon/daemon.hpp"

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

namespace frame::daemon {

class Replay {
 public:
  // Opens the sequence now, so that a bad directory fails at start (throws InputError).
  Replay(Daemon& daemon, const InputConfig& input);
  ~Replay();
  void start();
  void stop();
  bool done() const { return done_; }
  size_t played() const { return played_; }
  size_t total() const { return last_ - first_; }
  // Keyframes not played because the daemon restored them from its state (restart).
  size_t skipped() const { return skipped_; }

 private:
  void run();
  Daemon& daemon_;
  InputConfig input_;
  struct SequenceHolder;
  std::unique_ptr<SequenceHolder> seq_;
  size_t first_ = 0, last_ = 0;
  size_t skipped_ = 0;
  std::atomic<bool> done_{false};
  std::atomic<size_t> played_{0};
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace frame::daemon
