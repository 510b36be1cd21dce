// The narrow seam between the daemon and DDS. Plain C++ messages in, plain C++ messages
// out; each backend (Fast DDS, Cyclone DDS, in-process) maps them onto the IDL types of
// idl/frame.idl. Callbacks run on one delivery thread a transport (not the caller's, not a
// DDS receive thread), in arrival order: handlers may publish, must be thread-safe with
// respect to the rest of the program, and must not destroy their own transport. A handler
// that throws is logged and counted (counters()), and the next message is still delivered.
// Received messages are NOT validated here: handlers call validate() (transport/validate.hpp).
// Topics, type names and QoS: transport/README.md.
#pragma once

#include <array>
#include <cstddef>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "transport/messages.hpp"

namespace frame::transport {

// The messages (DescriptorBatch, Status, SubmapRequest, SubmapChunk, MergeResultMsg,
// KeyframeMsg) and their fields: transport/messages.hpp, the one list.

// Who published a received sample: the remote WRITER's participant, as the transport saw it
// on the wire. Robot ids inside messages are claims; this is what the caller checks them
// against (e.g. "only robot2's participant speaks for robot2").
struct Origin {
  // The participant GUID as 32 lowercase hex digits (GUID prefix, then the participant
  // entity id 000001c1): the same string on_participant reports, and the same for one
  // remote participant whichever vendor receives. inproc: "inproc:<domain>:<n>".
  // Empty when the backend could not tell (Cyclone: the writer was no longer matched).
  std::string participant;
};

// One handler a message (FRAME_WIRE_MESSAGES: on_descriptors, on_status, on_submap_request,
// on_submap_chunk, on_merge_result, on_keyframe), called as handler(message, origin).
#define FRAME_DECLARE_HANDLER(Msg, Idl, topic, handler, ...) \
  std::function<void(const Msg&, const Origin&)> handler;
struct Handlers {
  FRAME_WIRE_MESSAGES(FRAME_DECLARE_HANDLER)
  // A remote participant appeared (true) or left (false); the string is the backend's
  // identifier of it (GUID), not a robot id: robot ids come with the first Status.
  std::function<void(const std::string& participant, bool alive)> on_participant;
};
#undef FRAME_DECLARE_HANDLER

// What a transport's delivery path has absorbed instead of dying (see counters()).
struct TransportCounters {
  uint64_t handler_faults = 0;  // handler calls that threw (logged; delivery went on)
  uint64_t dropped = 0;         // received messages dropped: the delivery queue was full
  uint64_t receive_faults = 0;  // samples that threw while being taken or mapped on the DDS
                                // receive thread (logged, dropped)
};

// DDS Security (OMG DDS Security 1.1 builtin plugins: PKI-DH authentication,
// Access-Permissions access control, AES-GCM-GMAC cryptography). Paths are local files;
// `frame security init/add-robot` writes them. transport/README.md "DDS Security".
struct SecurityCounters {
  std::atomic<uint64_t> identity_mismatch{0};
};
struct SecurityConfig {
  bool enabled = false;
  std::string identity_ca;     // PEM certificate of the swarm CA that signs robot certificates
  std::string certificate;     // PEM certificate of this robot (subject CN=<robot_id>,O=<swarm>)
  std::string private_key;     // PEM private key of `certificate` (mode 0600)
  std::string permissions_ca;  // PEM certificate of the CA that signs governance and permissions
  std::string governance;      // S/MIME-signed governance document
  std::string permissions;     // S/MIME-signed permissions document of this robot
  // Samples dropped because their publisher field (robot_id / requester / responder) is
  // not the partition they arrived on: a certified robot speaking for another. Shared by
  // copies of the config, so whoever built the transport can read it.
  std::shared_ptr<SecurityCounters> counters = std::make_shared<SecurityCounters>();
};

struct TransportConfig {
  std::string backend = "fastdds";  // "fastdds" | "cyclonedds" | "inproc"
  int domain_id = 0;
  // Interfaces DDS may use. The default is loopback only: nothing leaves the machine
  // unless the config names a real interface.
  std::vector<std::string> interfaces{"lo"};
  std::vector<std::string> peers;             // unicast peers (Cyclone Peers / Fast DDS initial peers)
  std::string discovery_server;               // Fast DDS discovery server "ip:port", optional
  std::string participant_name = "framed";
  bool subscribe_keyframes = false;           // listen on frame/keyframes
  int history_depth = 64;                     // bounds memory of keyed histories
  // false: no shared-memory transport, every sample crosses UDP (and Wireshark sees it).
  // Fast DDS uses shared memory between participants of one host by default; Cyclone uses
  // none here (it would need iceoryx), the switch only says so in its XML.
  bool shared_memory = true;
  // With security enabled, every writer publishes in the partition `robot_id` (which the
  // robot's permissions allow it alone) and there is one reader a topic for each robot of
  // `swarm_robots` (partition = that id); a sample whose publisher field is not its
  // partition is dropped and counted. Without security: no partitions.
  std::string robot_id;
  // config swarm.robots: also the daemon's allow-list of robot ids (daemon/identity.hpp).
  std::vector<std::string> swarm_robots;
  SecurityConfig security;
};

class Transport {
 public:
  virtual ~Transport() = default;
  virtual std::string backend() const = 0;
  // Handlers are set before start(); start() creates the DDS entities.
  virtual void start(const Handlers& handlers) = 0;
  virtual void stop() = 0;

  // One overload a message of FRAME_WIRE_MESSAGES.
#define FRAME_DECLARE_PUBLISH(Msg, ...) virtual void publish(const Msg& m) = 0;
  FRAME_WIRE_MESSAGES(FRAME_DECLARE_PUBLISH)
#undef FRAME_DECLARE_PUBLISH

  // Totals since construction; thread-safe.
  virtual TransportCounters counters() const = 0;
};

// Throws std::invalid_argument naming the backend when it is unknown or not built.
// Semantics common to all backends: a transport never receives its own publications;
// publish() before start() or after stop() is a no-op.
std::unique_ptr<Transport> make_transport(const TransportConfig& config);

// Comma-separated names of the backends built into this library, e.g. "inproc, fastdds".
std::string available_backends();

}  // namespace frame::transport
