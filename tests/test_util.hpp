// Helpers shared by the tests: locating ../shared/data and skipping without it, the source
// tree, temporary directories, whole-file reads and writes, waiting for a condition, and the
// small synthetic ring world of the daemon tests.
#pragma once

#include "core/common/types.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

namespace frame::test {

inline std::string data_dir() {
  if (const char* env = std::getenv("FRAME_DATA_DIR")) return env;
  return FRAME_DATA_DIR;
}

inline std::string data_path(const std::string& rel) { return data_dir() + "/" + rel; }

inline bool have_data(const std::string& rel) { return std::filesystem::exists(data_path(rel)); }

// A file of the source tree (config/defaults.yaml, config/examples/...).
inline std::string source_path(const std::string& rel) { return std::string(FRAME_SOURCE_DIR) + "/" + rel; }

// Polls f() every `poll` until it holds or timeout_s has passed; returns its last value.
// For conditions that are met by other threads or processes (discovery, delivery).
template <class F>
bool eventually(F f, double timeout_s, std::chrono::milliseconds poll = std::chrono::milliseconds(20)) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(poll);
  }
  return f();
}

// A fresh empty directory under the system's temporary directory, removed with its contents
// at the end of the scope: PREFIX_<pid>_<n>, so that parallel test processes do not meet.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "frame_test") {
    static std::atomic<int> counter{0};
    path = (std::filesystem::temp_directory_path() /
            (prefix + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++)))
               .string();
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  // The names of the entries in it, sorted.
  std::vector<std::string> files() const {
    std::vector<std::string> out;
    for (const auto& e : std::filesystem::directory_iterator(path)) out.push_back(e.path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
  }

  std::string path;
};

// The whole file ("" when it cannot be read).
inline std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// Replaces the file by `bytes` (plainly: for test fixtures, not atomically).
inline void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// ---- a synthetic ring world (daemon tests) ---------------------------------------------
// A closed wall around the sensor, 6 +- 2 m away with three bulges, 5 rings 0.5 m apart:
// enough structure for a descriptor and a map, in 3600 points. `phase` turns the bulges.
inline Cloud ring_scan(double phase) {
  Cloud c;
  for (int i = 0; i < 720; ++i) {
    const double a = i * M_PI / 360.0;
    const double r = 6.0 + 2.0 * std::sin(3 * a + phase);
    for (int z = -2; z <= 2; ++z) c.emplace_back(r * std::cos(a), r * std::sin(a), 0.5 * z);
  }
  return c;
}

// The sensor that sees ring_scan: 5 beams over +-15 deg, given (not estimated).
inline SensorInfo ring_sensor() {
  SensorInfo s;
  s.beams = 5;
  s.vfov_min_deg = -15;
  s.vfov_max_deg = 15;
  s.estimated = false;
  return s;
}

}  // namespace frame::test

// Skips the test with a clear message when a real-data folder is missing.
#define FRAME_REQUIRE_DATA(rel)                                                              \
  do {                                                                                       \
    if (!frame::test::have_data(rel))                                                        \
      GTEST_SKIP() << "real data not found at " << frame::test::data_path(rel)               \
                   << " (../shared/data is absent; see its README); skipping";               \
  } while (0)
