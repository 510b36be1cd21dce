#include "daemon/submap_client.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <random>

namespace frame::daemon {

SubmapClient::SubmapClient(std::string own_id, Publish publish)
    : own_id_(std::move(own_id)), publish_(std::move(publish)) {
  // Random start: a restarted daemon's ids do not meet chunks addressed to its predecessor.
  next_id_ = static_cast<uint32_t>(std::random_device{}() & 0x7fffffff) + 1;
}

std::optional<Cloud> SubmapClient::request(const std::string& responder, int keyframe, double radius,
                                           double timeout_s, int retries, SubmapRequestStats* stats) {
  SubmapRequestStats local;
  SubmapRequestStats& st = stats ? *stats : local;
  for (int attempt = 0; attempt <= retries; ++attempt) {
    transport::SubmapRequest req;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (cancelled_) return std::nullopt;
      req.request_id = next_id_++;
      pending_[req.request_id] = std::make_unique<Pending>(req.request_id);
    }
    req.requester = own_id_;
    req.responder = responder;
    req.keyframe = keyframe;
    req.radius = static_cast<float>(radius);
    ++st.attempts;
    publish_(req);

    std::unique_lock<std::mutex> lock(mutex_);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    Pending* p = pending_.at(req.request_id).get();
    cv_.wait_until(lock, deadline, [&] { return cancelled_ || p->reassembler.complete(); });
    st.wire_bytes += p->wire_bytes;
    if (p->reassembler.complete()) {
      Cloud points = p->reassembler.points();
      pending_.erase(req.request_id);
      st.points = points.size();
      st.answered = true;
      return points;
    }
    const uint32_t got = p->reassembler.chunks_received(), of = p->reassembler.chunk_count();
    pending_.erase(req.request_id);
    if (cancelled_) return std::nullopt;
    spdlog::warn("sphere request {} to {} (keyframe {}) timed out after {:.1f} s ({} of {} chunks){}",
                 req.request_id, responder, keyframe, timeout_s, got, of,
                 attempt < retries ? ", retrying" : ", giving up");
  }
  return std::nullopt;
}

void SubmapClient::on_chunk(const transport::SubmapChunk& chunk) {
  if (chunk.requester != own_id_) return;
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = pending_.find(chunk.request_id);
  if (it == pending_.end()) return;  // late reply of an abandoned attempt
  const auto r = it->second->reassembler.add(chunk);
  if (r == transport::SubmapReassembler::Add::accepted) {
    it->second->wire_bytes += transport::wire_bytes(chunk);
    if (it->second->reassembler.complete()) cv_.notify_all();
  } else if (r == transport::SubmapReassembler::Add::bad_crc || r == transport::SubmapReassembler::Add::inconsistent) {
    spdlog::warn("sphere reply {} from {}: chunk {} rejected ({})", chunk.request_id, chunk.responder, chunk.chunk,
                 r == transport::SubmapReassembler::Add::bad_crc ? "bad crc32" : "inconsistent");
  }
}

void SubmapClient::cancel() {
  std::lock_guard<std::mutex> lock(mutex_);
  cancelled_ = true;
  cv_.notify_all();
}

}  // namespace frame::daemon
