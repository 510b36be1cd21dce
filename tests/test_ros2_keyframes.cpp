// Pairing clouds with poses by header.stamp (either may come first), keyframes by distance
// and angle, poses from ROS messages, and registered (map-frame) clouds brought back to the
// sensor frame.
#include "transport/ros2/keyframes.hpp"

#include <gtest/gtest.h>

#include <limits>

using namespace frame;
using namespace frame::transport::ros2;

namespace {

Pose at(double x, double yaw_deg = 0) {
  Pose T = Pose::Identity();
  T.linear() = Rz(yaw_deg * M_PI / 180.0);
  T.translation() = Eigen::Vector3d(x, 0, 0);
  return T;
}

}  // namespace

TEST(Ros2Pairing, CloudAfterItsPose) {
  PosePairer<int> p(PairingConfig{0.01});
  EXPECT_TRUE(p.add_pose(10.000, at(1)).empty());
  EXPECT_TRUE(p.add_pose(10.100, at(2)).empty());
  auto pairs = p.add_cloud(10.104, 7);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].cloud, 7);
  EXPECT_DOUBLE_EQ(pairs[0].stamp, 10.104);
  EXPECT_NEAR(pairs[0].pose.translation().x(), 2.0, 1e-12);
}

TEST(Ros2Pairing, NearestPoseWins) {
  PosePairer<int> p(PairingConfig{0.05});
  p.add_pose(1.00, at(1));
  p.add_pose(1.03, at(2));
  p.add_pose(1.06, at(3));
  auto pairs = p.add_cloud(1.052, 1);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_NEAR(pairs[0].pose.translation().x(), 3.0, 1e-12);
}

TEST(Ros2Pairing, CloudBeforeItsPoseWaits) {
  PosePairer<int> p(PairingConfig{0.01});
  p.add_pose(5.0, at(0));
  EXPECT_TRUE(p.add_cloud(5.1, 1).empty());
  EXPECT_EQ(p.waiting(), 1u);
  auto pairs = p.add_pose(5.105, at(4));
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].cloud, 1);
  EXPECT_NEAR(pairs[0].pose.translation().x(), 4.0, 1e-12);
  EXPECT_EQ(p.waiting(), 0u);
}

TEST(Ros2Pairing, OutsideTheToleranceIsDroppedWithItsReason) {
  PosePairer<int> p(PairingConfig{0.01});
  p.add_pose(1.0, at(0));
  p.add_pose(2.0, at(1));
  // Between two poses, 0.5 s from each: no pose can come any more (poses are in order).
  EXPECT_TRUE(p.add_cloud(1.5, 1).empty());
  EXPECT_EQ(p.dropped(PairDrop::no_pose), 1u);
  EXPECT_EQ(p.waiting(), 0u);
  // Ahead of the poses: waits, then a pose beyond it and its tolerance drops it.
  EXPECT_TRUE(p.add_cloud(2.5, 2).empty());
  EXPECT_EQ(p.waiting(), 1u);
  EXPECT_TRUE(p.add_pose(2.52, at(2)).empty());
  EXPECT_EQ(p.dropped(PairDrop::no_pose), 2u);
  EXPECT_EQ(p.waiting(), 0u);
}

TEST(Ros2Pairing, WaitingCloudsAreBounded) {
  PairingConfig c{0.01};
  c.max_waiting_clouds = 2;
  PosePairer<int> p(c);
  p.add_cloud(1.0, 1);
  p.add_cloud(1.1, 2);
  p.add_cloud(1.2, 3);
  EXPECT_EQ(p.waiting(), 2u);
  EXPECT_EQ(p.dropped(PairDrop::queue_full), 1u);
  auto pairs = p.add_pose(1.1, at(1));  // cloud 1 (the oldest) is gone
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].cloud, 2);
}

TEST(Ros2Pairing, PoseMemoryIsBounded) {
  PairingConfig c{0.01};
  c.pose_memory_s = 1.0;
  PosePairer<int> p(c);
  for (int i = 0; i <= 300; ++i) p.add_pose(i * 0.01, at(i));
  EXPECT_TRUE(p.add_cloud(0.5, 1).empty());  // forgotten: older than 3.0 - 1.0
  EXPECT_EQ(p.dropped(PairDrop::no_pose), 1u);
  EXPECT_EQ(p.add_cloud(2.5, 2).size(), 1u);
}

TEST(Ros2Keyframes, DistanceAndAngle) {
  KeyframeSelector s(KeyframeThresholds{1.0, 15.0});
  EXPECT_TRUE(s.accept(at(0)));
  EXPECT_FALSE(s.accept(at(0.5)));
  EXPECT_FALSE(s.accept(at(0.99, 10)));
  EXPECT_TRUE(s.accept(at(1.0)));        // 1 m from the first keyframe
  EXPECT_FALSE(s.accept(at(1.2, 14)));
  EXPECT_TRUE(s.accept(at(1.2, 16)));    // turned on the spot
  EXPECT_FALSE(s.accept(at(1.2, 16)));
  // due() alone does not move the reference.
  EXPECT_TRUE(s.due(at(5)));
  EXPECT_TRUE(s.due(at(5)));
  s.taken(at(5));
  EXPECT_FALSE(s.due(at(5.5, 10)));
}

TEST(Ros2Keyframes, PoseFromMessage) {
  PoseMsg m;
  m.position = {1, 2, 3};
  const double h = std::sqrt(0.5);
  m.orientation = {0, 0, h, h};  // 90 deg about z
  Pose T;
  ASSERT_EQ(to_pose(m, T), PoseError::none);
  EXPECT_NEAR((T * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(1, 3, 3)).norm(), 0.0, 1e-12);
  const PoseMsg back = from_pose(T);
  EXPECT_NEAR(back.orientation.z, h, 1e-12);
  EXPECT_NEAR(back.position.y, 2, 1e-12);
  m.orientation = {0, 0, 0, 0};
  EXPECT_EQ(to_pose(m, T), PoseError::bad_quaternion);
  m.orientation = {0, 0, 0, 1.01};
  EXPECT_EQ(to_pose(m, T), PoseError::bad_quaternion);
  m.orientation = {0, 0, 0, 1.0005};  // a sender's rounding: normalised
  EXPECT_EQ(to_pose(m, T), PoseError::none);
  m.position.x = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(to_pose(m, T), PoseError::not_finite);
}

TEST(Ros2Keyframes, RegisteredCloudBackToTheSensorFrame) {
  Pose T = at(10, 30);
  T.translation().z() = 2;
  Cloud sensor = {{1, 0, 0}, {0, 2, 0}, {3, -1, 0.5}};
  Cloud map;
  for (const auto& p : sensor) map.push_back((T.cast<float>() * p));
  to_sensor_frame(map, T);
  for (size_t i = 0; i < sensor.size(); ++i) EXPECT_LT((map[i] - sensor[i]).norm(), 1e-5);
}
