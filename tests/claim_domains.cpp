// claim_domains N -- COMMAND [ARG...]
// Claims N DDS test domains (test_domain.hpp) and execs COMMAND with FRAME_TEST_DOMAINS set
// to them, space-separated. The lock files stay open across the exec, so the domains are
// held while COMMAND and its children live: the shell tests take their domains by the same
// code as the C++ tests, and ctest runs them under this program (tests/monitoring.cmake).
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#include "test_domain.hpp"

namespace {

constexpr int kMaxDomains = 8;  // the shell tests use 2-3; more is a typo, not a need

int usage(const char* why) {
  std::fprintf(stderr, "claim_domains: %s\nusage: claim_domains N -- COMMAND [ARG...]   (N in 1..%d)\n", why,
               kMaxDomains);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4 || std::strcmp(argv[2], "--") != 0) return usage("expected N, --, and a command");
  char* end = nullptr;
  errno = 0;
  const long n = std::strtol(argv[1], &end, 10);
  if (errno != 0 || end == argv[1] || *end != '\0' || n < 1 || n > kMaxDomains)
    return usage((std::string("N is '") + argv[1] + "'").c_str());
  std::string domains;
  try {
    for (int k = 0; k < n; ++k)
      domains += (k ? " " : "") + std::to_string(frame::test::claim_domain(k, frame::test::OnExec::keep));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  if (::setenv("FRAME_TEST_DOMAINS", domains.c_str(), 1) != 0) {
    std::fprintf(stderr, "claim_domains: setenv: %s\n", std::strerror(errno));
    return 1;
  }
  ::execvp(argv[3], argv + 3);
  std::fprintf(stderr, "claim_domains: cannot run %s: %s\n", argv[3], std::strerror(errno));
  return 127;
}
