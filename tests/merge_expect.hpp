// The merge tests on real splits: the scoreboard case each one is about, and what they ask
// of a published transform, each said once.
#pragma once

#include "bench/scoreboard.hpp"
#include "core/common/types.hpp"
#include "core/pipeline/merge.hpp"
#include "core/verify/verify.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

namespace frame::test {

// The case `index` (from 0) of the scoreboard's balm group `kind` when bench_scoreboard runs
// with `seed` (the group's rng seeded seed + the group's index, as bench_scoreboard seeds it).
// A test is about that one case, so a draw that no longer starts with `label` throws (a fatal
// failure of the test) rather than testing another case.
inline scoreboard::BalmCase balm_split(const DescriptorBackend& backend, scoreboard::BalmKind kind, uint64_t seed,
                                       int index, const std::string& label) {
  const scoreboard::BalmData b = scoreboard::load_balm(data_path("balm"), backend);
  const scoreboard::BalmSplit s = scoreboard::nth_balm_split(b, kind, seed + static_cast<int>(kind), index);
  if (s.label.rfind(label, 0) != 0) throw std::runtime_error("the split drawn changed: " + s.label + ", not " + label);
  return scoreboard::balm_case(b, s);
}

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
