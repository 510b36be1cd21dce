// sensor.yaml reader (core/io/text_readers.hpp): any text gives a sensor within range, or
// an InputError (yaml-cpp's own exceptions must not escape).
#include "core/io/sequence.hpp"
#include "core/io/text_readers.hpp"
#include "tests/fuzz/fuzz_common.hpp"

#include <cmath>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const frame::SensorInfo s = frame::parse_sensor_yaml(std::string(frame::fuzz::bytes(data, size)), "sensor.yaml");
    if (!(s.vfov_min_deg < s.vfov_max_deg) || !std::isfinite(s.max_range_m) || s.max_range_m <= 0 || s.beams < 0)
      std::abort();
  } catch (const frame::InputError&) {
  }
  return 0;
}
