// Checks of a loaded robot config against this host, run by `framed --check-config`, at the
// start of framed and by the `frame` commands that take --config. config/config.cpp checks
// what the file says; these check what it names here (interfaces, the replay sequence), so
// that a failure is bad config (exit 2) naming the file and the key, not a fault at start
// (exit 1) deep in a DDS vendor or in the replay thread.
#pragma once

#include "config/config.hpp"

#include <string>

namespace frame::daemon {

// network.interfaces (each has an IPv4 address here), network.peers and
// network.discovery_server (IPv4[:port]). Throws ConfigError(file, key, reason).
void check_network(const DaemonConfig& c, const std::string& file);

// input.source replay: input.sequence opens as a sequence and [input.first, input.last)
// selects at least one of its scans. `sequence_key` is the key to name (a command-line
// override names its option instead, e.g. "--sequence"). Throws ConfigError.
void check_input(const DaemonConfig& c, const std::string& file, const std::string& sequence_key = "input.sequence");

}  // namespace frame::daemon

namespace frame::cli {
using daemon::check_input;
using daemon::check_network;
}  // namespace frame::cli
