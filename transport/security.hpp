// DDS Security for both DDS backends: the builtin plugins' properties, the checks of the
// files they read, and the partition rule that binds a message to the certificate that
// sent it (transport/README.md "DDS Security").
//
// Why partitions: access control decides who may write a topic, not what a sample says.
// Each robot's permissions (signed by the swarm CA, bound to its certificate's subject)
// allow it to publish only in the partition named after its robot id; every writer of a
// secured transport is in that partition, and a reader exists per swarm robot with
// partition = that robot's id. A sample whose publisher field differs from the partition
// it arrived on was sent by a certified robot speaking for another: dropped and counted.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "transport/transport.hpp"
#include "transport/wire.hpp"

namespace frame::transport {

using Properties = std::vector<std::pair<std::string, std::string>>;

// With security disabled: nothing. Enabled: every file must be a readable, non-empty
// regular file, robot_id a valid partition name, swarm_robots non-empty and valid.
// Throws std::invalid_argument naming the field and the file.
void check_security(const TransportConfig& config);

// "file:" + absolute path, the URI form Cyclone's builtin plugins read (Fast DDS's want
// "file://" + path).
std::string file_uri(const std::string& path);

// Participant properties of the builtin plugins: Fast DDS 2.9 (PropertyPolicy) and
// Cyclone DDS 0.10 (dds_qset_prop). Both use the OMG names for the files.
Properties fastdds_security_properties(const SecurityConfig& s);
Properties cyclone_security_properties(const SecurityConfig& s);

// The partitions a secured transport reads: every swarm robot once, and its own id.
std::vector<std::string> reader_partitions(const TransportConfig& config);

// The field of each message naming the robot that published it (FRAME_WIRE_MESSAGES):
// it must equal the partition the sample arrived on.
template <class Msg>
const std::string& publisher_of(const Msg& m) {
  return Wire<Msg>::publisher(m);
}

// True when a sample read on `partition` may be delivered (and counts it when not).
// An empty partition is the unsecured case: no check.
template <class Msg>
bool publisher_matches_partition(const Msg& m, const std::string& partition,
                                 SecurityCounters* counters) {
  if (partition.empty() || publisher_of(m) == partition) return true;
  if (counters) counters->identity_mismatch.fetch_add(1, std::memory_order_relaxed);
  return false;
}

}  // namespace frame::transport
