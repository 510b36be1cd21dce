#include "daemon/preflight.hpp"

#include "core/io/sequence.hpp"
#include "transport/net_util.hpp"

#include <stdexcept>

namespace frame::daemon {

namespace {
// net_util's messages begin with "transport: "; the key says where it comes from.
std::string reason_of(const std::exception& e) {
  std::string s = e.what();
  const std::string prefix = "transport: ";
  if (s.rfind(prefix, 0) == 0) s.erase(0, prefix.size());
  return s;
}
}  // namespace

void check_network(const DaemonConfig& c, const std::string& file) {
  if (c.transport.backend == "inproc") return;  // no network at all
  try {
    transport::interface_addresses(c.transport.interfaces);
  } catch (const std::exception& e) {
    throw ConfigError(file, "network.interfaces", reason_of(e));
  }
  for (const auto& p : c.transport.peers) {
    try {
      transport::parse_host_port(p);
    } catch (const std::exception& e) {
      throw ConfigError(file, "network.peers", reason_of(e));
    }
  }
  if (!c.transport.discovery_server.empty()) {
    try {
      transport::parse_host_port(c.transport.discovery_server);
    } catch (const std::exception& e) {
      throw ConfigError(file, "network.discovery_server", reason_of(e));
    }
  }
}

void check_input(const DaemonConfig& c, const std::string& file, const std::string& sequence_key) {
  if (c.input.source != "replay") return;
  Sequence seq;
  try {
    seq = open_sequence(c.input.sequence);
  } catch (const InputError& e) {
    throw ConfigError(file, sequence_key, e.what());
  }
  const size_t last = std::min(c.input.last, seq.size());
  if (c.input.first >= last)
    throw ConfigError(file, "input.first",
                      std::to_string(c.input.first) + " selects no scan of " + c.input.sequence + " (it has " +
                          std::to_string(seq.size()) + ")");
}

}  // namespace frame::daemon
