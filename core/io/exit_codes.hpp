// The exit codes of `frame` and `framed`, one list for both binaries and their --help.
#pragma once

namespace frame {

enum ExitCode : int {
  kExitOk = 0,          // done; `frame merge`: merged
  kExitRuntime = 1,     // a fault at run time (internal error, cannot start, I/O failure)
  kExitBadInput = 2,    // bad input or config: a malformed file, an unusable sequence, a bad option
  kExitNoOverlap = 3,   // `frame merge`: both sequences usable, no overlap found
  // framed: SIGTERM/SIGINT, then the stop did not finish within kStopGraceS and the
  // process ended itself. Results were persisted as they changed, but threads were cut:
  // not a clean stop. 4, not 1, so that a supervisor can tell it from a start-up fault.
  kExitForcedStop = 4,
};

// For --help footers.
inline const char* exit_codes_help() {
  return "Exit codes: 0 ok (merge: merged), 1 runtime fault, 2 bad input or config, 3 no overlap (merge; export: a "
         "robot heard but linked by no result), "
         "4 forced stop (framed: the stop took longer than its grace period).";
}

}  // namespace frame
