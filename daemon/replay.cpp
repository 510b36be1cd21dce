#include "daemon/replay.hpp"

#include "core/io/sequence.hpp"

#include <spdlog/spdlog.h>

#include <chrono>

namespace frame::daemon {

struct Replay::SequenceHolder {
  Sequence seq;
};

Replay::Replay(Daemon& daemon, const InputConfig& input)
    : daemon_(daemon), input_(input), seq_(std::make_unique<SequenceHolder>()) {
  seq_->seq = open_sequence(input.sequence);
  first_ = std::min(input.first, seq_->seq.size());
  last_ = std::min(input.last, seq_->seq.size());
  if (first_ >= last_) throw InputError(input.sequence + ": the keyframe range [" + std::to_string(input.first) + ", " +
                                        (input.last == SIZE_MAX ? std::string("end") : std::to_string(input.last)) +
                                        ") of the sequence is empty");
}

Replay::~Replay() { stop(); }

void Replay::start() { thread_ = std::thread([this] { run(); }); }

void Replay::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void Replay::run() {
  const Sequence& seq = seq_->seq;
  spdlog::info("replaying {} keyframes [{}, {}) of {} at {} Hz", last_ - first_, first_, last_, seq.dir, input_.rate_hz);
  const auto t0 = std::chrono::steady_clock::now();
  const auto period = std::chrono::duration<double>(1.0 / input_.rate_hz);
  for (size_t k = first_; k < last_; ++k) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      const auto due = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * double(k - first_));
      if (cv_.wait_until(lock, due, [&] { return stop_; })) return;
    }
    try {
      Cloud scan = load_scan(seq, k);
      const double stamp = k < seq.times.size() ? seq.times[k] : 0.0;
      daemon_.add_keyframe(std::move(scan), seq.poses[k], stamp, &seq.sensor);
      ++played_;
    } catch (const InputError& e) {
      spdlog::warn("replay: scan {} skipped: {}", k, e.what());
    }
  }
  done_ = true;
  spdlog::info("replay finished: {} keyframes", played_.load());
}

}  // namespace frame::daemon
