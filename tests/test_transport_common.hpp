// Shared by the transport tests and tests/transport_peer.cpp: sample messages of every
// type, field-wise equality, a domain id from the PID, a small waiting collector.
#pragma once

#include "test_domain.hpp"
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <condition_variable>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "transport/transport.hpp"

namespace frame::test {

using namespace frame::transport;

// A domain of this process alone (test_domain.hpp), one per offset.
inline int test_domain(int offset = 0) { return claim_domain(offset); }

inline Pose12 sample_pose(double s) {
  Pose12 p{};
  for (int i = 0; i < 12; ++i) p[static_cast<std::size_t>(i)] = s * (i + 1) + 0.125;
  return p;
}

// Every field set (not through the quantiser: exact values, so a round trip can compare bit
// for bit); the rotation is a unit quaternion, so that validate() accepts the batch.
inline DescriptorBatch sample_batch(const std::string& robot, uint32_t batch, int keyframes, int nq = 64) {
  DescriptorBatch b;
  b.robot_id = robot;
  b.batch = batch;
  b.backend = "scan_context_v1";
  b.origin = {1234.5 + batch, -98.25, 3.125};
  for (int k = 0; k < keyframes; ++k) {
    KeyframeDescriptorMsg kf;
    kf.keyframe = static_cast<int32_t>(batch * 1000 + static_cast<uint32_t>(k));
    kf.position = {0.5f * static_cast<float>(k), -0.25f * static_cast<float>(k), 0.125f};
    const float half = 0.05f * static_cast<float>(k);  // a rotation about z by 0.1 k rad
    kf.rotation = {0.0f, 0.0f, std::sin(half), std::cos(half)};
    kf.q_offset = 0.001f * static_cast<float>(k);
    kf.q_step = 0.015625f;
    kf.q_codes.resize(static_cast<std::size_t>(nq));
    for (int i = 0; i < nq; ++i) kf.q_codes[static_cast<std::size_t>(i)] = static_cast<uint8_t>((7 * i + k) % 256);
    b.keyframes.push_back(std::move(kf));
  }
  return b;
}

inline Status sample_status(const std::string& robot) {
  Status s;
  s.robot_id = robot;
  s.version = "0.1.0";
  s.descriptor_backend = "scan_context_v1";
  s.keyframes = 1234;
  s.map_points = 9876543210ull;
  s.instance = 0xDEADBEEFCAFEF00Dull;
  s.stamp = 1765650000.25;
  return s;
}

inline SubmapRequest sample_request(const std::string& requester, uint32_t id) {
  SubmapRequest r;
  r.requester = requester;
  r.responder = "responder-x";
  r.request_id = id;
  r.keyframe = 42;
  r.radius = 25.5f;
  return r;
}

inline MergeResultMsg sample_merge(const std::string& robot, const std::string& peer) {
  MergeResultMsg m;
  m.robot_id = robot;
  m.peer_id = peer;
  m.status = "merged";
  m.T_own_peer = sample_pose(0.25);
  m.own_keyframe = 7;
  m.peer_keyframe = 9;
  m.fitness = 0.93;
  m.rmse_m = 0.041;
  m.inlier_ratio = 0.71;
  m.min_eigenvalue = 123.5;
  m.stamp = 1765650001.5;
  m.via = "robot-c";
  return m;
}

inline KeyframeMsg sample_keyframe(const std::string& robot, int points) {
  KeyframeMsg k;
  k.robot_id = robot;
  k.keyframe = 17;
  k.pose = sample_pose(1.5);
  k.stamp = 1765650002.75;
  k.xyz.resize(static_cast<std::size_t>(points) * 3);
  for (std::size_t i = 0; i < k.xyz.size(); ++i) k.xyz[i] = 0.01f * static_cast<float>(i % 1000);
  return k;
}

// Field-wise equality from the messages' field list (transport/messages.hpp):
// EXPECT_EQ(first_difference(a, b), "") names the first field that differs.
template <class Msg>
bool same(const Msg& a, const Msg& b) {
  return first_difference(a, b).empty();
}

// Everything a transport received, thread-safe, with waiting.
struct Collector {
  std::mutex m;
  std::condition_variable cv;
  std::vector<DescriptorBatch> descriptors;
  std::vector<Status> status;
  std::vector<SubmapRequest> requests;
  std::vector<SubmapChunk> chunks;
  std::vector<MergeResultMsg> merges;
  std::vector<KeyframeMsg> keyframes;
  std::map<std::string, bool> participants;  // last alive state a participant
  std::vector<std::pair<std::string, bool>> participant_events;

  // The origin of every message received, whatever its type, in arrival order.
  std::vector<Origin> origins;

  template <class T>
  void push(std::vector<T>& v, const T& x, const Origin& o) {
    {
      std::lock_guard<std::mutex> l(m);
      v.push_back(x);
      origins.push_back(o);
    }
    cv.notify_all();
  }

  Handlers handlers() {
    Handlers h;
    h.on_descriptors = [this](const DescriptorBatch& x, const Origin& o) { push(descriptors, x, o); };
    h.on_status = [this](const Status& x, const Origin& o) { push(status, x, o); };
    h.on_submap_request = [this](const SubmapRequest& x, const Origin& o) { push(requests, x, o); };
    h.on_submap_chunk = [this](const SubmapChunk& x, const Origin& o) { push(chunks, x, o); };
    h.on_merge_result = [this](const MergeResultMsg& x, const Origin& o) { push(merges, x, o); };
    h.on_keyframe = [this](const KeyframeMsg& x, const Origin& o) { push(keyframes, x, o); };
    h.on_participant = [this](const std::string& p, bool alive) {
      {
        std::lock_guard<std::mutex> l(m);
        participants[p] = alive;
        participant_events.emplace_back(p, alive);
      }
      cv.notify_all();
    };
    return h;
  }

  // Waits until pred() (called under the lock) holds or the timeout passes.
  bool wait(const std::function<bool()>& pred, double seconds = 10.0) {
    std::unique_lock<std::mutex> l(m);
    return cv.wait_for(l, std::chrono::duration<double>(seconds), pred);
  }

  int alive_participants() {
    int n = 0;
    for (const auto& [p, a] : participants) n += a ? 1 : 0;
    return n;
  }
};


// Publishing from a DDS callback: an exception there would terminate the process.
template <class F>
void safe(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "echo: publish failed: %s\n", e.what());
  }
}

}  // namespace frame::test
