// Topic names, QoS and participant settings shared by the DDS backends (documented in
// transport/README.md). Each backend applies them in one place: Fast DDS in
// participant_qos() and make_endpoints(), Cyclone in cyclone_config_xml() and make_qos().
#pragma once

#include <cstdint>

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

// Writers block at most this long when a reliable reader's history is full, then write()
// throws (seconds). Long enough for a slow reader to take a sphere reply's 64 chunks; short
// enough that a dead reader does not hold a handler (and its delivery thread) for long.
inline constexpr int kWriterMaxBlockingS = 5;

// ---- participant settings: the same for both vendors -----------------------------------------

// Discovery lease (seconds): a participant that stops announcing itself (crashed, unplugged)
// is dropped this long after its last announcement. A clean exit is seen at once, except
// that Fast DDS 2.9 misses a Cyclone participant's goodbye and waits for the lease: 5 s keeps
// that leave within the daemon's peer_timeout_s (10 s) and what the tests wait for (12 s).
inline constexpr int kDiscoveryLeaseS = 5;
// Participant announcements (seconds): 5 a lease, so 4 lost in a row are still no leave; one
// SPDP packet (~0.5 kB) a second a participant. Fast DDS: leaseDuration_announcementperiod;
// Cyclone: Discovery/SPDPInterval.
inline constexpr int kDiscoveryAnnouncementS = 1;
// Reliable writers' heartbeat period (milliseconds), sent only while a writer has samples
// not yet acknowledged: a reader that lost the last samples of a burst (the last chunk of a
// sphere) learns of them and asks again within this time, and a deleted writer's lingering
// samples are acknowledged sooner, so a stop is quicker. Cyclone's default; Fast DDS's is 3 s.
inline constexpr int kHeartbeatPeriodMs = 100;
// UDP socket buffers (bytes), send and receive: a sphere reply is a burst of chunks of up to
// 96 KiB each (kMaxChunkPoints); the Linux default of 208 kB holds two of them. The kernel caps
// it at net.core.rmem_max / wmem_max unless those are raised.
inline constexpr int kSocketBufferBytes = 4 * 1024 * 1024;
// The SPDP multicast group of the DDS-RTPS specification (9.6.1.4.1), both vendors' default,
// named so that a Fast DDS participant given initial peers still announces itself there.
inline constexpr uint8_t kDiscoveryMulticastGroup[4] = {239, 255, 0, 1};
inline constexpr const char* kDiscoveryMulticastAddress = "239.255.0.1";
// RTPS well-known ports (DDS-RTPS 9.6.1.1): port base PB 7400 and domain gain DG 250, so the
// discovery multicast port of domain d is 7400 + 250 d (7400 for domain 0).
inline constexpr int kRtpsPortBase = 7400;
inline constexpr int kRtpsDomainGain = 250;
inline constexpr int discovery_multicast_port(int domain_id) { return kRtpsPortBase + kRtpsDomainGain * domain_id; }
// Fast DDS discovery server port when config transport.discovery_server gives none: the
// port that `fastdds discovery` listens on by default (Fast DDS only: Cyclone has no server).
inline constexpr uint16_t kDiscoveryServerPort = 11811;

}  // namespace frame::transport
