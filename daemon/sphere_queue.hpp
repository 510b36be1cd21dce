// The sphere requests waiting to be served: one bounded queue a requester, served in turn,
// so that a peer that floods requests delays only itself. Plain data, no threads.
#pragma once

#include "transport/transport.hpp"

#include <cstddef>
#include <deque>
#include <map>
#include <optional>
#include <string>

namespace frame::daemon {

struct SphereQueuePolicy {
  // A merge asks for one sphere at a time (plus one retry in flight), so an honest
  // requester never has more than 2 waiting; 4 leaves room for a concurrent export.
  size_t max_per_requester = 4;
  // Requesters with something queued: beyond the swarm's size only strangers queue.
  size_t max_requesters = 64;
};

enum class Enqueue {
  queued,          // new, at the back of its requester's queue
  coalesced,       // the same sphere (keyframe, radius) was queued for this requester: its
                   // request id is replaced by the newer one (the requester waits on that)
  replaced_oldest, // the requester's queue was full: its oldest request (which it has timed
                   // out on by now) made room
  refused,         // too many requesters queued already
};
const char* to_string(Enqueue e);

class SphereRequestQueue {
 public:
  explicit SphereRequestQueue(SphereQueuePolicy policy = {}) : policy_(policy) {}

  Enqueue push(const transport::SubmapRequest& r);
  // The next request, round-robin over the requesters; nullopt when empty.
  std::optional<transport::SubmapRequest> pop();
  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  void clear();

 private:
  SphereQueuePolicy policy_;
  std::map<std::string, std::deque<transport::SubmapRequest>> by_requester_;
  std::string last_served_;  // round-robin position
  size_t size_ = 0;
};

}  // namespace frame::daemon
