// What the swarm tests (tests/swarm_harness.hpp) and the swarm bench (bench/bench_swarm.cpp)
// read of a running `framed`: its results.json (the atomic file Daemon::state_json() writes)
// and its CPU time and peak memory from /proc. One copy for both.
#pragma once

#include <nlohmann/json.hpp>

#include <sys/types.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>

namespace frame::test {

// dir/results.json parsed, or a null json while it is absent (the daemon has not written it
// yet) or does not parse (atomic writes make that unexpected; the caller polls again).
inline nlohmann::json read_results_json(const std::filesystem::path& state_dir) {
  std::ifstream in(state_dir / "results.json");
  if (!in) return nlohmann::json();
  try {
    return nlohmann::json::parse(in);
  } catch (...) {
    return nlohmann::json();
  }
}

struct ProcessUsage {
  double cpu_s = 0.0;     // user + system (/proc/PID/stat fields 14 and 15)
  double peak_mib = 0.0;  // VmHWM (/proc/PID/status)
};

// Zeros for a process that is gone (or pid <= 0).
inline ProcessUsage process_usage(pid_t pid) {
  ProcessUsage u;
  if (pid <= 0) return u;
  std::ifstream st("/proc/" + std::to_string(pid) + "/stat");
  const std::string s((std::istreambuf_iterator<char>(st)), {});
  // The command name (field 2) may hold spaces and parentheses: count fields after the last ')'.
  const auto close = s.rfind(')');
  if (close != std::string::npos && close + 2 <= s.size()) {
    std::istringstream rest(s.substr(close + 2));
    std::string f;
    long long utime = 0, stime = 0;
    for (int i = 3; i <= 15 && rest >> f; ++i) {
      if (i == 14) utime = std::stoll(f);
      if (i == 15) stime = std::stoll(f);
    }
    u.cpu_s = static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
  }
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) u.peak_mib = std::stod(line.substr(6)) / 1024.0;
  return u;
}

}  // namespace frame::test
