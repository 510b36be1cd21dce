#include "daemon/transform_json.hpp"

#include "core/common/pose_check.hpp"

#include <cmath>

namespace frame::daemon {

nlohmann::json transform_json(const Pose& T) {
  nlohmann::json m = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < 4; ++c) row.push_back(T.matrix()(r, c));
    m.push_back(std::move(row));
  }
  return m;
}

std::optional<Pose> transform_from_json(const nlohmann::json& j, std::string* why) {
  auto fail = [&](const char* reason) -> std::optional<Pose> {
    if (why) *why = reason;
    return std::nullopt;
  };
  if (!j.is_array() || j.size() != 4) return fail("a transform is a 4x4 array of numbers");
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r) {
    const auto& row = j[static_cast<size_t>(r)];
    if (!row.is_array() || row.size() != 4) return fail("a transform is a 4x4 array of numbers");
    for (int c = 0; c < 4; ++c) {
      if (!row[static_cast<size_t>(c)].is_number()) return fail("a transform holds numbers only");
      M(r, c) = row[static_cast<size_t>(c)].get<double>();
    }
  }
  if (!(M.row(3).array() == Eigen::RowVector4d(0, 0, 0, 1).array()).all())
    return fail("a transform's last row is 0 0 0 1");
  Pose T = Pose::Identity();
  T.matrix() = M;
  if (auto p = pose_problem(T)) return fail(describe(*p));
  return T;
}

}  // namespace frame::daemon
