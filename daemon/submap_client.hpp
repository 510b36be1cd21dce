// The requesting side of the sphere protocol: publish a SubmapRequest, collect the
// SubmapChunk replies (transport/submap_codec.hpp reassembles and checks them), and wait
// with a timeout. A lost or late reply is retried under a new request id (so that chunks
// of an abandoned attempt are ignored); after the last attempt the caller gets nullopt.
// A chunk is accepted only when it answers a pending request of ours, names the responder
// that request was sent to, and comes from a participant that may speak for that responder
// (SpeaksFor): a stranger's chunk cannot start or poison a reassembly. Rejected chunks are
// counted (rejected_chunks()) and logged, never thrown.
// Thread-safe: request() blocks the merge worker, on_chunk() runs on transport threads.
#pragma once

#include "core/common/types.hpp"
#include "transport/submap_codec.hpp"
#include "transport/transport.hpp"

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>

namespace frame::daemon {

struct SubmapRequestStats {
  int attempts = 0;
  size_t wire_bytes = 0;     // of the chunks of the successful attempt (and partial ones)
  size_t points = 0;
  bool answered = false;
};

class SubmapClient {
 public:
  using Publish = std::function<void(const transport::SubmapRequest&)>;
  // May the participant `origin` speak for robot `robot_id`? (The daemon knows which
  // participant announced which robot.) Called under the client's lock: must not call back.
  using SpeaksFor = std::function<bool(const std::string& robot_id, const transport::Origin& origin)>;
  // speaks_for empty: every origin is believed (no identity binding, e.g. tools).
  SubmapClient(std::string own_id, Publish publish, SpeaksFor speaks_for = {},
               transport::WireLimits limits = {});

  void set_speaks_for(SpeaksFor speaks_for);

  // Blocks until the sphere is complete, every attempt timed out, or cancel(). *w (when
  // given): the responder's packed w of the keyframe, as chunk 0 brought it (header checked
  // by validate(); its size against the backend is the caller's).
  std::optional<Cloud> request(const std::string& responder, int keyframe, double radius, double timeout_s,
                               int retries, SubmapRequestStats* stats = nullptr, PackedW* w = nullptr);

  // Feeds one received chunk (any requester: those not ours are ignored, not counted).
  void on_chunk(const transport::SubmapChunk& chunk, const transport::Origin& origin);

  // Chunks addressed to us that were refused: wrong responder, an origin that may not
  // speak for it, invalid (validate()), bad crc32 or inconsistent with the reassembly.
  uint64_t rejected_chunks() const { return rejected_.load(); }

  // Wakes every waiting request(), which returns nullopt; later requests fail at once.
  void cancel();

 private:
  struct Pending {
    Pending(uint32_t id, std::string to, const transport::WireLimits& limits)
        : reassembler(id, limits), responder(std::move(to)) {}
    transport::SubmapReassembler reassembler;
    std::string responder;  // the robot the request was sent to: the only one that may answer
    size_t wire_bytes = 0;
  };
  void reject(const transport::SubmapChunk& chunk, const transport::Origin& origin, const std::string& why);

  std::string own_id_;
  Publish publish_;
  SpeaksFor speaks_for_;
  transport::WireLimits limits_;
  std::atomic<uint64_t> rejected_{0};
  std::mutex mutex_;
  std::condition_variable cv_;
  std::map<uint32_t, std::unique_ptr<Pending>> pending_;
  uint32_t next_id_;
  bool cancelled_ = false;
};

}  // namespace frame::daemon
