// Shared by the fuzz targets: a documented bad-input error is the expected answer to a bad
// input; any other exception escapes and libFuzzer reports it as a crash, as it does a
// sanitizer finding (every bad input must get a clear error, nothing else).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace frame::fuzz {

inline std::string_view bytes(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

}  // namespace frame::fuzz
