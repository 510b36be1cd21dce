// What the merge tests on real splits ask of a published transform, said once.
#pragma once

#include "core/common/types.hpp"
#include "core/pipeline/merge.hpp"
#include "core/verify/verify.hpp"

#include <gtest/gtest.h>

namespace frame::test {

// Whether the merge published a T12 within the scoreboard's 0.20 m / 1.0 deg of the truth,
// measured at the accepted fit's peer keyframe (where the data is). On failure it says the
// decision, or the errors.
inline testing::AssertionResult right_at_match(const MergeOutcome& m, const Pose& truth) {
  if (m.status != MergeStatus::Merged) return testing::AssertionFailure() << "not merged: " << describe(m.decision);
  const Eigen::Vector3d at = m.hypotheses[m.decision.accepted].peer_position;
  const double t = (truth * at - m.T_own_peer * at).norm(), r = rotation_error_deg(truth, m.T_own_peer);
  if (t <= 0.20 && r <= 1.0) return testing::AssertionSuccess();
  return testing::AssertionFailure() << "T_e " << t << " m, R_e " << r << " deg (0.20 m / 1.0 deg allowed)";
}

}  // namespace frame::test
