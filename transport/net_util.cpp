#include "transport/net_util.hpp"

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>

#include <algorithm>
#include <stdexcept>

namespace frame::transport {
namespace {

bool is_ipv4(const std::string& s) {
  in_addr a{};
  return inet_pton(AF_INET, s.c_str(), &a) == 1;
}

}  // namespace

std::vector<std::string> interface_addresses(const std::vector<std::string>& interfaces) {
  const std::vector<std::string> names =
      interfaces.empty() ? std::vector<std::string>{"lo"} : interfaces;
  std::vector<std::string> out;
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) throw std::runtime_error("getifaddrs failed");
  for (const auto& name : names) {
    std::vector<std::string> found;
    if (is_ipv4(name)) {
      found.push_back(name);
    } else {
      for (ifaddrs* it = list; it; it = it->ifa_next) {
        if (!it->ifa_addr || it->ifa_addr->sa_family != AF_INET || name != it->ifa_name) continue;
        char buf[INET_ADDRSTRLEN] = {};
        const auto* sin = reinterpret_cast<const sockaddr_in*>(it->ifa_addr);
        if (inet_ntop(AF_INET, &sin->sin_addr, buf, sizeof buf)) found.emplace_back(buf);
      }
    }
    if (found.empty()) {
      freeifaddrs(list);
      throw std::invalid_argument("transport: interface '" + name + "' has no IPv4 address");
    }
    for (auto& a : found)
      if (std::find(out.begin(), out.end(), a) == out.end()) out.push_back(a);
  }
  freeifaddrs(list);
  return out;
}

bool loopback_only(const std::vector<std::string>& interfaces) {
  for (const auto& a : interface_addresses(interfaces))
    if (a.rfind("127.", 0) != 0) return false;
  return true;
}

HostPort parse_host_port(const std::string& s) {
  HostPort hp;
  const auto colon = s.rfind(':');
  hp.host = colon == std::string::npos ? s : s.substr(0, colon);
  if (colon != std::string::npos) {
    const std::string p = s.substr(colon + 1);
    if (p.empty() || p.size() > 5 || !std::all_of(p.begin(), p.end(), ::isdigit) ||
        std::stoi(p) > 65535)
      throw std::invalid_argument("transport: bad port in '" + s + "'");
    hp.port = static_cast<uint16_t>(std::stoi(p));
  }
  if (!is_ipv4(hp.host))
    throw std::invalid_argument("transport: '" + s + "' is not an IPv4 address[:port]");
  return hp;
}

}  // namespace frame::transport
