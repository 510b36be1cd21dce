// Topic names and QoS shared by the DDS backends (documented in transport/README.md).
#pragma once

namespace frame::transport {

constexpr const char* kTopicDescriptors = "frame/descriptors";
constexpr const char* kTopicStatus = "frame/status";
constexpr const char* kTopicSubmapRequest = "frame/submap_request";
constexpr const char* kTopicSubmapReply = "frame/submap_reply";
constexpr const char* kTopicMergeResult = "frame/merge_result";
constexpr const char* kTopicKeyframes = "frame/keyframes";

struct TopicQos {
  bool reliable = true;
  bool transient_local = false;
  bool keep_all = false;   // KEEP_ALL with max_samples (writer blocks when full), else KEEP_LAST depth
  int depth = 1;
  int max_samples = 0;     // KEEP_ALL only
};

// Reliable, transient-local, keep-last history_depth a (robot_id, batch).
inline TopicQos descriptor_qos(int depth) { return {true, true, false, depth, 0}; }
// Best-effort, volatile, keep-last 1 a robot_id.
inline TopicQos status_qos() { return {false, false, false, 1, 0}; }
// Reliable, volatile, keep-all (bounded).
inline TopicQos request_qos() { return {true, false, true, 1, 256}; }
inline TopicQos reply_qos() { return {true, false, true, 1, 256}; }
// Reliable, transient-local, keep-last 1 a (robot_id, peer_id).
inline TopicQos merge_qos() { return {true, true, false, 1, 0}; }
// Reliable, volatile, keep-all bounded by history_depth samples.
inline TopicQos keyframe_qos(int depth) { return {true, false, true, 1, depth}; }

}  // namespace frame::transport
