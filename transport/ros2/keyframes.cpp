#include "transport/ros2/keyframes.hpp"

namespace frame::transport::ros2 {

const char* to_string(PoseError e) {
  switch (e) {
    case PoseError::none: return "none";
    case PoseError::not_finite: return "not_finite";
    case PoseError::bad_quaternion: return "bad_quaternion";
  }
  return "unknown";
}

const char* to_string(PairDrop d) {
  switch (d) {
    case PairDrop::no_pose: return "no_pose";
    case PairDrop::queue_full: return "queue_full";
    case PairDrop::count: break;
  }
  return "unknown";
}

PoseError to_pose(const PoseMsg& m, Pose& out) {
  const double v[7] = {m.position.x, m.position.y, m.position.z, m.orientation.x,
                       m.orientation.y, m.orientation.z, m.orientation.w};
  for (double x : v)
    if (!std::isfinite(x)) return PoseError::not_finite;
  Eigen::Quaterniond q(m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z);
  if (std::abs(q.norm() - 1.0) > kQuaternionNormTolerance) return PoseError::bad_quaternion;
  q.normalize();
  out = Pose::Identity();
  out.linear() = q.toRotationMatrix();
  out.translation() = Eigen::Vector3d(m.position.x, m.position.y, m.position.z);
  return PoseError::none;
}

PoseMsg from_pose(const Pose& T) {
  PoseMsg m;
  m.position = {T.translation().x(), T.translation().y(), T.translation().z()};
  Eigen::Quaterniond q(T.linear());
  q.normalize();
  m.orientation = {q.x(), q.y(), q.z(), q.w()};
  return m;
}

bool KeyframeSelector::due(const Pose& T) const {
  if (!last_) return true;
  const Pose d = last_->inverse() * T;
  const double dist = d.translation().norm();
  const double angle_deg = std::abs(Eigen::AngleAxisd(d.linear()).angle()) * 180.0 / M_PI;
  return dist >= t_.min_distance_m || angle_deg >= t_.min_angle_deg;
}

void to_sensor_frame(Cloud& points, const Pose& T_map_sensor) {
  const Eigen::Isometry3f inv = T_map_sensor.inverse().cast<float>();
  for (auto& p : points) p = inv * p;
}

}  // namespace frame::transport::ros2
