// Is a pose usable as a robot's keyframe pose or as a transform between two robot maps?
// One owner for the question: the sequence reader, the daemon's inputs and the wire
// validation all ask here, so a pose accepted by one is accepted by all.
#pragma once

#include "core/common/types.hpp"

#include <cmath>
#include <optional>

namespace frame {

// |R R^T - I| and det(R) tolerance: poses.txt stores 6-9 significant digits, which leaves
// about 1e-6 of error; 1e-3 still rejects anything that is not a rotation.
constexpr double kRotationTolerance = 1e-3;
// No robot map spans more than this (1000 km, far beyond any exploration): a larger
// translation is a corrupt value (1e30, an uninitialised double), never a real pose.
constexpr double kMaxPoseTranslationM = 1.0e6;

enum class PoseProblem { not_finite, not_rotation, translation_too_large };

inline const char* to_string(PoseProblem p) {
  switch (p) {
    case PoseProblem::not_finite: return "not_finite";
    case PoseProblem::not_rotation: return "not_rotation";
    case PoseProblem::translation_too_large: return "translation_too_large";
  }
  return "unknown";
}

// What is wrong with T, or nullopt when it is a rigid motion within range.
inline std::optional<PoseProblem> pose_problem(const Pose& T) {
  if (!T.matrix().allFinite()) return PoseProblem::not_finite;
  const Eigen::Matrix3d R = T.linear();
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > kRotationTolerance ||
      std::abs(R.determinant() - 1.0) > kRotationTolerance)
    return PoseProblem::not_rotation;
  if (T.translation().cwiseAbs().maxCoeff() > kMaxPoseTranslationM) return PoseProblem::translation_too_large;
  return std::nullopt;
}

// A sentence for logs and error messages.
inline const char* describe(PoseProblem p) {
  switch (p) {
    case PoseProblem::not_finite: return "the pose is not finite";
    case PoseProblem::not_rotation: return "the pose's 3x3 part is not a rotation";
    case PoseProblem::translation_too_large: return "the pose's translation is beyond 1e6 m";
  }
  return "the pose is unusable";
}

}  // namespace frame
