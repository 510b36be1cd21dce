// Helpers shared by the tests: locating ../shared/data and skipping without it.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace frame::test {

inline std::string data_dir() {
  if (const char* env = std::getenv("FRAME_DATA_DIR")) return env;
  return FRAME_DATA_DIR;
}

inline std::string data_path(const std::string& rel) { return data_dir() + "/" + rel; }

inline bool have_data(const std::string& rel) { return std::filesystem::exists(data_path(rel)); }

}  // namespace frame::test

// Skips the test with a clear message when a real-data folder is missing.
#define FRAME_REQUIRE_DATA(rel)                                                              \
  do {                                                                                       \
    if (!frame::test::have_data(rel))                                                        \
      GTEST_SKIP() << "real data not found at " << frame::test::data_path(rel)               \
                   << " (../shared/data is absent; see its README); skipping";               \
  } while (0)
