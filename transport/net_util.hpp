// Interface names -> IPv4 addresses, peer strings -> address and port (shared by the DDS
// backends). Loopback-only is the default: an empty list means "lo".
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace frame::transport {

// IPv4 addresses of the named interfaces ("lo", "eth0", or a literal "192.168.1.5").
// Throws std::invalid_argument for a name without an IPv4 address.
std::vector<std::string> interface_addresses(const std::vector<std::string>& interfaces);

// True when every entry of `interfaces` is a loopback interface/address (or the list is empty).
bool loopback_only(const std::vector<std::string>& interfaces);

struct HostPort {
  std::string host;
  uint16_t port = 0;  // 0: not given
};
// "10.0.0.2", "10.0.0.2:7410"; throws std::invalid_argument on anything else.
HostPort parse_host_port(const std::string& s);

}  // namespace frame::transport
