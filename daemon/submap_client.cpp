#include "daemon/submap_client.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <random>

namespace frame::daemon {

SubmapClient::SubmapClient(std::string own_id, Publish publish, SpeaksFor speaks_for,
                           transport::WireLimits limits)
    : own_id_(std::move(own_id)),
      publish_(std::move(publish)),
      speaks_for_(std::move(speaks_for)),
      limits_(limits) {
  // Random start: a restarted daemon's ids do not meet chunks addressed to its predecessor.
  next_id_ = static_cast<uint32_t>(std::random_device{}() & 0x7fffffff) + 1;
}

void SubmapClient::set_speaks_for(SpeaksFor speaks_for) {
  std::lock_guard<std::mutex> lock(mutex_);
  speaks_for_ = std::move(speaks_for);
}

std::optional<Cloud> SubmapClient::request(const std::string& responder, int keyframe, double radius,
                                           double timeout_s, int retries, SubmapRequestStats* stats,
                                           PackedW* w) {
  SubmapRequestStats local;
  SubmapRequestStats& st = stats ? *stats : local;
  for (int attempt = 0; attempt <= retries; ++attempt) {
    transport::SubmapRequest req;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (cancelled_) return std::nullopt;
      req.request_id = next_id_++;
      pending_[req.request_id] = std::make_unique<Pending>(req.request_id, responder, limits_);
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
      if (w) *w = p->reassembler.w();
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

void SubmapClient::reject(const transport::SubmapChunk& chunk, const transport::Origin& origin,
                          const std::string& why) {
  const uint64_t n = ++rejected_;
  // The 1st to 10th, then the 16th, 32nd, ...: a flood is visible without filling the log.
  if (n <= 10 || (n & (n - 1)) == 0)
    spdlog::warn("sphere reply {} claiming responder '{}' from participant {}: chunk {} rejected ({}; {} rejected so far)",
                 chunk.request_id, chunk.responder, origin.participant.empty() ? "?" : origin.participant,
                 chunk.chunk, why, n);
}

void SubmapClient::on_chunk(const transport::SubmapChunk& chunk, const transport::Origin& origin) {
  if (chunk.requester != own_id_) return;
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = pending_.find(chunk.request_id);
  if (it == pending_.end()) return;  // late reply of an abandoned attempt
  Pending& p = *it->second;
  if (chunk.responder != p.responder) {
    reject(chunk, origin, "request " + std::to_string(chunk.request_id) + " was sent to '" + p.responder + "'");
    return;
  }
  if (speaks_for_) {
    bool may = false;
    try {
      may = speaks_for_(chunk.responder, origin);
    } catch (const std::exception& e) {
      spdlog::error("sphere reply {}: the speaks-for check threw: {}", chunk.request_id, e.what());
    }
    if (!may) {
      reject(chunk, origin, "this participant does not speak for '" + chunk.responder + "'");
      return;
    }
  }
  using Add = transport::SubmapReassembler::Add;
  const Add r = p.reassembler.add(chunk);
  switch (r) {
    case Add::accepted:
      p.wire_bytes += transport::wire_bytes(chunk);
      if (p.reassembler.complete()) cv_.notify_all();
      break;
    case Add::invalid:
      reject(chunk, origin, p.reassembler.last_rejection() ? transport::describe(*p.reassembler.last_rejection())
                                                           : std::string("invalid"));
      break;
    case Add::bad_crc: reject(chunk, origin, "bad crc32"); break;
    case Add::bad_payload:
      reject(chunk, origin, std::string("payload does not decode: ") +
                                transport::to_string(p.reassembler.last_payload_error()->check));
      break;
    case Add::inconsistent: reject(chunk, origin, "inconsistent with the chunks received"); break;
    case Add::duplicate:
    case Add::other_request: break;
  }
}

void SubmapClient::cancel() {
  std::lock_guard<std::mutex> lock(mutex_);
  cancelled_ = true;
  cv_.notify_all();
}

}  // namespace frame::daemon
