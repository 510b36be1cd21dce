// Where a bench finds ../shared/data: $FRAME_DATA_DIR, else the path the build was
// configured with (FRAME_DATA_DIR, bench/CMakeLists.txt).
#pragma once

#include <cstdlib>
#include <string>

namespace frame::bench {

inline std::string data_dir() {
  if (const char* env = std::getenv("FRAME_DATA_DIR")) return env;
  return FRAME_DATA_DIR;
}

}  // namespace frame::bench
