// The robot config parser (frame::parse_config): any text gives a config or a ConfigError.
#include "config/config.hpp"
#include "tests/fuzz/fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    frame::parse_config(std::string(frame::fuzz::bytes(data, size)), "fuzz.yaml", "/nonexistent");
  } catch (const frame::ConfigError&) {
  }
  return 0;
}
