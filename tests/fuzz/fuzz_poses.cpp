// poses.txt, times.txt and calib.txt readers (core/io/text_readers.hpp): any text gives
// rigid poses within range, or an InputError.
#include "core/common/pose_check.hpp"
#include "core/io/sequence.hpp"
#include "core/io/text_readers.hpp"
#include "tests/fuzz/fuzz_common.hpp"

#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text = frame::fuzz::bytes(data, size);
  size_t n_poses = 0;
  try {
    const auto poses = frame::parse_poses(text, "poses.txt");
    for (const auto& T : poses)
      if (frame::pose_problem(T)) std::abort();  // the reader's contract: every pose usable
    n_poses = poses.size();
  } catch (const frame::InputError&) {
  }
  try {
    // As times.txt: one time a line, as many as the lines hold.
    size_t lines = 0;
    for (char c : text) lines += c == '\n';
    frame::parse_times(text, "times.txt", n_poses ? n_poses : lines);
  } catch (const frame::InputError&) {
  }
  try {
    if (frame::pose_problem(frame::parse_calib_tr(text, "calib.txt"))) std::abort();
  } catch (const frame::InputError&) {
  }
  // A single pose line (frame-indexed files, format_pose_line's inverse).
  if (const auto T = frame::parse_pose_line(std::string(text)); T && frame::pose_problem(*T)) std::abort();
  return 0;
}
