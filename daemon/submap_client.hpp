// The requesting side of the sphere protocol: publish a SubmapRequest, collect the
// SubmapChunk replies (transport/submap_codec.hpp reassembles and checks them), and wait
// with a timeout. A lost or late reply is retried under a new request id (so that chunks
// of an abandoned attempt are ignored); after the last attempt the caller gets nullopt.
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
  SubmapClient(std::string own_id, Publish publish);

  // Blocks until the sphere is complete, every attempt timed out, or cancel().
  std::optional<Cloud> request(const std::string& responder, int keyframe, double radius, double timeout_s,
                               int retries, SubmapRequestStats* stats = nullptr);

  // Feeds one received chunk (any requester: those not ours are ignored).
  void on_chunk(const transport::SubmapChunk& chunk);

  // Wakes every waiting request(), which returns nullopt; later requests fail at once.
  void cancel();

 private:
  struct Pending {
    explicit Pending(uint32_t id) : reassembler(id) {}
    transport::SubmapReassembler reassembler;
    size_t wire_bytes = 0;
  };
  std::string own_id_;
  Publish publish_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::map<uint32_t, std::unique_ptr<Pending>> pending_;
  uint32_t next_id_;
  bool cancelled_ = false;
};

}  // namespace frame::daemon
