// DDS domain ids for tests. ctest runs test processes side by side (-j, one a core), and two
// processes on one domain see each other's robots: same names, another participant, so each
// believes the other's daemons are impostors or peers. A process claims each domain it uses
// by an flock on a file named after it, held until the process ends (the kernel drops it
// even on a crash), so that no two live test processes share a domain. The shell tests run
// under tests/claim_domains.cpp, which claims theirs here and keeps the locks across exec.
#pragma once

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>

namespace frame::test {

// 1..230: 0 is the vendors' default (a user's robots may be there), and Fast DDS's port
// formula and the config's check end at 230 (config: domain_id "outside 0..230").
constexpr int kFirstTestDomain = 1;
constexpr int kLastTestDomain = 230;

// Whether a claim's lock passes to a program this process execs (claim_domains) or ends
// with this process image (every test binary: its children are vendors' helpers and peers
// that must not hold a domain after the test).
enum class OnExec { release, keep };

// The domain held for `key` by this process: the same key gives the same domain for the
// life of the process, another key another domain. Throws when every domain is held.
inline int claim_domain(int key, OnExec on_exec = OnExec::release) {
  static std::mutex m;
  static std::map<int, int> held;  // key -> domain
  std::lock_guard<std::mutex> l(m);
  if (auto it = held.find(key); it != held.end()) return it->second;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "frame-test-domains";
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  const int span = kLastTestDomain - kFirstTestDomain + 1;
  // Start from the pid so that processes rarely contend for the same first file.
  const int start = static_cast<int>((static_cast<long>(::getpid()) * 7 + key * 31) % span);
  for (int i = 0; i < span; ++i) {
    const int domain = kFirstTestDomain + (start + i) % span;
    bool mine = false;
    for (const auto& [k, d] : held) mine = mine || d == domain;
    if (mine) continue;
    const std::string path = (dir / std::to_string(domain)).string();
    const int fd = ::open(path.c_str(), O_RDONLY | O_CREAT | (on_exec == OnExec::release ? O_CLOEXEC : 0), 0666);
    if (fd < 0) throw std::runtime_error("claim_domain: cannot open " + path);
    if (::flock(fd, LOCK_EX | LOCK_NB) == 0) {
      held[key] = domain;  // fd stays open: the lock lives as long as the process
      return domain;
    }
    ::close(fd);
  }
  throw std::runtime_error("claim_domain: every test domain is held by another process");
}

}  // namespace frame::test
