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
  // Restart without loss: keyframe k of [first, last) is own keyframe k, so the keyframes
  // the daemon restored from its snapshot are not played again.
  const size_t restored = daemon_.stats().restored_keyframes;
  if (restored > 0) {
    if (restored > last_ - first_)
      spdlog::warn("replay: {} keyframes restored from the state, more than the {} of [{}, {}) of {}; playing nothing "
                   "(is state_dir another run's?)",
                   restored, last_ - first_, first_, last_, input.sequence);
    else
      spdlog::info("replay: {} keyframes restored from the state; resuming at keyframe {}", restored, first_ + restored);
    skipped_ = std::min(restored, last_ - first_);
  }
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
  const size_t begin = first_ + skipped_;
  spdlog::info("replaying {} keyframes [{}, {}) of {} at {} Hz", last_ - begin, begin, last_, seq.dir, input_.rate_hz);
  const auto t0 = std::chrono::steady_clock::now();
  const auto period = std::chrono::duration<double>(1.0 / input_.rate_hz);
  for (size_t k = begin; k < last_; ++k) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      const auto due = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * double(k - begin));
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
