// The JSON of a merge decision (core/verify's Decision): why a merge was accepted or
// refused, as `frame merge` prints it and the daemon's results.json keeps it per merge.
// Shape (every check and rule with its value, limit and margin, in the check's unit):
//   {"outcome": "accepted" | "no_keyframes" | "no_hypotheses" | "none_passed" |
//               "only_confirmations" | "ambiguous" | "unconfirmed",
//    "summary": one line,
//    "support": n, "rivals": n, "discounted": n, "refuted": n, "groups": n, "hypotheses": n,
//    "lead": {"hypothesis", "candidate", "own_keyframe", "peer_keyframe"} | null,
//    "checks": [{"check", "value", "limit", "bound": "at_most"|"at_least", "passed",
//                "waiver": "none"|"strong_lead"|"wide_conditioned"|"blurred_surface", "margin"}],   // the lead's (or closest fit's)
//    "supporters": [{"hypothesis", "candidate", "confirmation", "own_keyframe",
//                    "peer_keyframe", "independent", "waived": [check names]}],
//    "rules": [{"rule": "rivals"|"dominance"|"context"|"support"|"look_alike"|"peer_look_alike"|"strong_lead"|"strong_lead_eigenvalue"|"strong_lead_inlier_ratio", "value", "limit", "strict",
//               "passed", "margin"}]}                           // only the rules applied
// A value that is not finite (no look-alike at all: infinity) is written as null.
#pragma once

#include "core/verify/verify.hpp"

#include <nlohmann/json.hpp>

namespace frame::daemon {

nlohmann::json decision_json(const Decision& d);

}  // namespace frame::daemon
