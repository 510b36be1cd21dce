// Plain data shared by every stage of the pipeline:
// scans -> descriptors -> place index -> candidates -> submaps -> registration -> result.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <vector>

namespace frame {

// A point cloud is a plain array of points. Float storage halves memory and bandwidth;
// the math that needs it (GICP normal equations) accumulates in double.
using Cloud = std::vector<Eigen::Vector3f>;

// Rigid transform, p_target = T * p_source (the KITTI/data README convention).
using Pose = Eigen::Isometry3d;

// What a sequence says (or what was estimated) about the sensor that took its scans.
struct SensorInfo {
  int beams = 0;                // 0 = unknown
  double vfov_min_deg = -15.0;  // elevation of the lowest beam
  double vfov_max_deg = 15.0;   // elevation of the highest beam
  double max_range_m = 100.0;
  bool estimated = true;        // true when inferred from the data, not from sensor.yaml
};

// The two vectors of the paper for one keyframe, plus the pose they were taken at.
// q: orientation-invariant, place-dependent (retrieval). w: orientation-specific (yaw).
struct Descriptor {
  std::vector<float> q;
  std::vector<float> w;
};

struct KeyframeDescriptor {
  int keyframe = 0;      // index into the robot's keyframe sequence
  Pose T_map_sensor;     // full 6-DoF pose in the robot's own map frame
  Descriptor d;
};

// Yaw-only, gravity-aligned frame at a keyframe: the frame the descriptor is computed in.
// Roll and pitch are removed ("levelled"), the keyframe's yaw is kept.
inline Pose leveled_frame(const Pose& T_map_sensor) {
  const Eigen::Vector3d x = T_map_sensor.linear().col(0);
  double yaw = std::atan2(x.y(), x.x());
  // A sensor pitched near +-90 deg has no meaningful x heading; fall back to its y axis.
  if (std::hypot(x.x(), x.y()) < 1e-3) {
    const Eigen::Vector3d y = T_map_sensor.linear().col(1);
    yaw = std::atan2(y.y(), y.x()) - M_PI / 2;
  }
  Pose L = Pose::Identity();
  L.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  L.translation() = T_map_sensor.translation();
  return L;
}

inline Eigen::Matrix3d Rz(double yaw_rad) {
  return Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// Errors used by the accuracy checks: T_e = |t_gt - t|, R_e = angle(R_gt R^T) in degrees.
inline double translation_error(const Pose& gt, const Pose& T) {
  return (gt.translation() - T.translation()).norm();
}
inline double rotation_error_deg(const Pose& gt, const Pose& T) {
  const Eigen::AngleAxisd aa(gt.linear() * T.linear().transpose());
  return std::abs(aa.angle()) * 180.0 / M_PI;
}

}  // namespace frame
