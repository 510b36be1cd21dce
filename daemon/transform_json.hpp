// The one JSON shape of a rigid transform, for every file and command that prints or reads one
// (frame merge, frame results, frame export, results.json): a 4x4 row-major matrix of numbers,
// the last row 0 0 0 1. Nested rows read at a glance and paste into numpy or Eigen as they are.
#pragma once

#include "core/common/types.hpp"

#include <nlohmann/json.hpp>

#include <optional>
#include <string>

namespace frame::daemon {

nlohmann::json transform_json(const Pose& T);

// T from its JSON shape, or nullopt with *why set: not a 4x4 array of numbers, a last row that
// is not 0 0 0 1, or a matrix that pose_problem() refuses.
std::optional<Pose> transform_from_json(const nlohmann::json& j, std::string* why);

}  // namespace frame::daemon
