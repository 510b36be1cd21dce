#include "daemon/sphere_queue.hpp"

namespace frame::daemon {

const char* to_string(Enqueue e) {
  switch (e) {
    case Enqueue::queued: return "queued";
    case Enqueue::coalesced: return "coalesced";
    case Enqueue::replaced_oldest: return "replaced_oldest";
    case Enqueue::refused: return "refused";
  }
  return "unknown";
}

Enqueue SphereRequestQueue::push(const transport::SubmapRequest& r) {
  auto it = by_requester_.find(r.requester);
  if (it == by_requester_.end()) {
    if (by_requester_.size() >= policy_.max_requesters) return Enqueue::refused;
    it = by_requester_.emplace(r.requester, std::deque<transport::SubmapRequest>{}).first;
  }
  auto& q = it->second;
  for (auto& waiting : q)
    if (waiting.keyframe == r.keyframe && waiting.radius == r.radius && waiting.responder == r.responder) {
      waiting.request_id = r.request_id;
      return Enqueue::coalesced;
    }
  Enqueue result = Enqueue::queued;
  if (q.size() >= policy_.max_per_requester) {
    q.pop_front();
    --size_;
    result = Enqueue::replaced_oldest;
  }
  q.push_back(r);
  ++size_;
  return result;
}

std::optional<transport::SubmapRequest> SphereRequestQueue::pop() {
  if (by_requester_.empty()) return std::nullopt;
  auto it = by_requester_.upper_bound(last_served_);
  if (it == by_requester_.end()) it = by_requester_.begin();
  transport::SubmapRequest r = std::move(it->second.front());
  it->second.pop_front();
  --size_;
  last_served_ = it->first;
  if (it->second.empty()) by_requester_.erase(it);
  return r;
}

void SphereRequestQueue::clear() {
  by_requester_.clear();
  size_ = 0;
}

}  // namespace frame::daemon
