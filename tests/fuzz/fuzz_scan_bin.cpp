// KITTI .bin reader (core/io/point_file.hpp): any bytes give points or an InputError.
#include "core/io/point_file.hpp"
#include "core/io/sequence.hpp"
#include "tests/fuzz/fuzz_common.hpp"

#include <cmath>
#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const frame::Cloud c = frame::parse_kitti_bin(frame::fuzz::bytes(data, size), "fuzz.bin");
    for (const auto& p : c)
      if (!p.allFinite()) std::abort();  // the reader's contract: finite points only
  } catch (const frame::InputError&) {
  }
  return 0;
}
