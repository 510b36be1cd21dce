#include "transport/security.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <set>
#include <stdexcept>

namespace frame::transport {
namespace {

// DDS partition names are fnmatch patterns: a robot id with one of these would match
// other robots' partitions.
constexpr const char* kPartitionWildcards = "*?[]\\";
// The documents of `frame security` cover domains 0..230, the most Cyclone 0.10's access
// control parser accepts in a governance or permissions document.
constexpr int kMaxSecuredDomainId = 230;

void check_partition_name(const std::string& what, const std::string& id) {
  if (id.empty()) throw std::invalid_argument("security: " + what + " is empty (a partition needs a name)");
  if (id.find_first_of(kPartitionWildcards) != std::string::npos)
    throw std::invalid_argument("security: " + what + " \"" + id +
                                "\" contains a partition wildcard (* ? [ ] \\)");
}

void check_file(const char* field, const std::string& path) {
  if (path.empty()) throw std::invalid_argument(std::string("security.") + field + ": no file given");
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    throw std::invalid_argument(std::string("security.") + field + ": " + path + ": no such file");
  if (!S_ISREG(st.st_mode))
    throw std::invalid_argument(std::string("security.") + field + ": " + path + ": not a regular file");
  if (::access(path.c_str(), R_OK) != 0)
    throw std::invalid_argument(std::string("security.") + field + ": " + path + ": not readable");
  if (st.st_size == 0)
    throw std::invalid_argument(std::string("security.") + field + ": " + path + ": empty");
}

}  // namespace

void check_security(const TransportConfig& c) {
  const SecurityConfig& s = c.security;
  if (!s.enabled) return;
  check_file("identity_ca", s.identity_ca);
  check_file("certificate", s.certificate);
  check_file("private_key", s.private_key);
  check_file("permissions_ca", s.permissions_ca);
  check_file("governance", s.governance);
  check_file("permissions", s.permissions);
  if (c.domain_id < 0 || c.domain_id > kMaxSecuredDomainId)
    throw std::invalid_argument("security: domain_id " + std::to_string(c.domain_id) +
                                " is outside 0.." + std::to_string(kMaxSecuredDomainId) +
                                ", the domains a governance document can name");
  check_partition_name("robot_id", c.robot_id);
  if (c.swarm_robots.empty())
    throw std::invalid_argument("security: swarm.robots is empty: a secured transport reads one "
                                "partition per swarm robot");
  for (const auto& r : c.swarm_robots) check_partition_name("swarm robot", r);
}

std::string file_uri(const std::string& path) {
  return "file:" + std::filesystem::absolute(path).lexically_normal().string();
}

Properties fastdds_security_properties(const SecurityConfig& s) {
  // Fast DDS 2.9 accepts only "file://" + path ("Unsupported URI format" otherwise).
  const auto file_uri = [](const std::string& p) {
    return "file://" + std::filesystem::absolute(p).lexically_normal().string();
  };
  const std::string auth = "dds.sec.auth.builtin.PKI-DH.";
  const std::string access = "dds.sec.access.builtin.Access-Permissions.";
  return {
      {"dds.sec.auth.plugin", "builtin.PKI-DH"},
      {auth + "identity_ca", file_uri(s.identity_ca)},
      {auth + "identity_certificate", file_uri(s.certificate)},
      {auth + "private_key", file_uri(s.private_key)},
      {"dds.sec.access.plugin", "builtin.Access-Permissions"},
      {access + "permissions_ca", file_uri(s.permissions_ca)},
      {access + "governance", file_uri(s.governance)},
      {access + "permissions", file_uri(s.permissions)},
      {"dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC"},
  };
}

Properties cyclone_security_properties(const SecurityConfig& s) {
  // Debian's libddsc finds the plugin libraries by these names in its own directory
  // (/usr/lib/<arch>/libddsc0debian/lib<name>.so).
  return {
      {"dds.sec.auth.library.path", "dds_security_auth"},
      {"dds.sec.auth.library.init", "init_authentication"},
      {"dds.sec.auth.library.finalize", "finalize_authentication"},
      {"dds.sec.auth.identity_ca", file_uri(s.identity_ca)},
      {"dds.sec.auth.identity_certificate", file_uri(s.certificate)},
      {"dds.sec.auth.private_key", file_uri(s.private_key)},
      {"dds.sec.crypto.library.path", "dds_security_crypto"},
      {"dds.sec.crypto.library.init", "init_crypto"},
      {"dds.sec.crypto.library.finalize", "finalize_crypto"},
      {"dds.sec.access.library.path", "dds_security_ac"},
      {"dds.sec.access.library.init", "init_access_control"},
      {"dds.sec.access.library.finalize", "finalize_access_control"},
      {"dds.sec.access.permissions_ca", file_uri(s.permissions_ca)},
      {"dds.sec.access.governance", file_uri(s.governance)},
      {"dds.sec.access.permissions", file_uri(s.permissions)},
  };
}

std::vector<std::string> reader_partitions(const TransportConfig& c) {
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (const auto& r : c.swarm_robots)
    if (seen.insert(r).second) out.push_back(r);
  if (!c.robot_id.empty() && seen.insert(c.robot_id).second) out.push_back(c.robot_id);
  return out;
}

}  // namespace frame::transport
