// ros2::Node across vendors: every member of PoseStamped, Odometry, TFMessage and
// PointCloud2 arrives as sent (the two generated codes agree on the wire), and a cloud whose
// payload claims more fields than any driver sends is refused before the generated code
// allocates for it (Fast DDS) or by the decoder (Cyclone, whose CDR check bounds it already).
//
// THE NETWORK RULE: loopback only; the ROS domain is this process's alone (test_domain.hpp).
#include "test_domain.hpp"
#include "transport/ros2/node.hpp"
#include "transport/ros2/pointcloud2.hpp"

#include "test_util.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <mutex>
#include <thread>
#include <tuple>

namespace r2 = frame::transport::ros2;
using frame::test::eventually;

namespace {

std::unique_ptr<r2::Node> node(const std::string& backend, int domain, const std::string& name) {
  r2::NodeConfig c;
  c.backend = backend;
  c.domain_id = domain;
  c.name = name;
  return r2::make_node(c);
}

}  // namespace

class Ros2Node2Vendors : public ::testing::TestWithParam<std::tuple<std::string, std::string>> {};

TEST_P(Ros2Node2Vendors, EveryMemberArrives) {
  const auto [from, to] = GetParam();
  const int domain = frame::test::claim_domain(static_cast<int>(from.size() * 5 + to.size()));
  auto tx = node(from, domain, "tx");
  auto rx = node(to, domain, "rx");
  const r2::Qos q{true, false, 10};
  std::mutex m;
  std::vector<r2::PoseStamped> poses;
  std::vector<r2::Odometry> odoms;
  std::vector<r2::TFMessage> tfs;
  std::vector<r2::PointCloud2> clouds;
  rx->subscribe("rt/pose", q, std::function<void(r2::PoseStamped&&)>([&](r2::PoseStamped&& x) { std::lock_guard<std::mutex> l(m); poses.push_back(x); }));
  rx->subscribe("rt/odom", q, std::function<void(r2::Odometry&&)>([&](r2::Odometry&& x) { std::lock_guard<std::mutex> l(m); odoms.push_back(x); }));
  rx->subscribe("rt/tf", q, std::function<void(r2::TFMessage&&)>([&](r2::TFMessage&& x) { std::lock_guard<std::mutex> l(m); tfs.push_back(x); }));
  rx->subscribe("rt/cloud", q, std::function<void(r2::PointCloud2&&)>([&](r2::PointCloud2&& x) { std::lock_guard<std::mutex> l(m); clouds.push_back(x); }));
  tx->advertise_pose("rt/pose", q);
  tx->advertise_odometry("rt/odom", q);
  tx->advertise_tf("rt/tf", q);
  tx->advertise_cloud("rt/cloud", q);
  ASSERT_TRUE(eventually([&] {
    for (const char* t : {"rt/pose", "rt/odom", "rt/tf", "rt/cloud"})
      if (tx->matched_readers(t) < 1 || rx->matched_writers(t) < 1) return false;  // both sides: volatile
    return true;
  }, 20.0)) << "matched: pose " << tx->matched_readers("rt/pose") << ", odom " << tx->matched_readers("rt/odom")
            << ", tf " << tx->matched_readers("rt/tf") << ", cloud " << tx->matched_readers("rt/cloud")
            << "; rx sees writers: pose " << rx->matched_writers("rt/pose") << ", cloud " << rx->matched_writers("rt/cloud");
  EXPECT_THROW(tx->publish("rt/pose", r2::TFMessage{}), std::logic_error);  // wrong type for the topic

  r2::PoseStamped p;
  p.header = {r2::Time{-5, 999999999u}, "map"};
  p.pose = {{1.5, -2.25, 3.125}, {0.1, 0.2, 0.3, 0.9}};
  tx->publish("rt/pose", p);
  r2::Odometry o;
  o.header = {r2::Time{7, 8}, "odom"};
  o.child_frame_id = "base_link";
  o.pose = {{4, 5, 6}, {0, 0, 1, 0}};
  for (int i = 0; i < 36; ++i) o.pose_covariance[i] = i * 0.5, o.twist_covariance[i] = -i;
  o.linear = {0.1, 0.2, 0.3};
  o.angular = {-0.1, -0.2, -0.3};
  tx->publish("rt/odom", o);
  r2::TFMessage tf;
  tf.transforms.push_back({{r2::Time{1, 2}, "a/map"}, "b/map", {1, 2, 3}, {0, 0, 0, 1}});
  tf.transforms.push_back({{r2::Time{3, 4}, "a/map"}, "c/map", {-1, -2, -3}, {0.5, 0.5, 0.5, 0.5}});
  tx->publish("rt/tf", tf);
  frame::Cloud pts = {{1, 2, 3}, {4, 5, 6}};
  r2::PointCloud2 c = r2::encode_xyz(pts, {r2::Time{9, 10}, "lidar"});
  c.fields.push_back({"intensity", 12, 7, 1});
  c.is_bigendian = true;  // carried as sent (a flag on the wire, not a conversion)
  tx->publish("rt/cloud", c);
  r2::PointCloud2 wide = c;  // more fields than any driver: refused
  wide.fields.assign(2000, r2::PointField{"f", 0, 7, 1});
  tx->publish("rt/cloud", wide);

  ASSERT_TRUE(eventually([&] {
    std::lock_guard<std::mutex> l(m);
    return !poses.empty() && !odoms.empty() && !tfs.empty() && !clouds.empty();
  }, 10.0)) << poses.size() << " poses, " << odoms.size() << " odometry, " << tfs.size() << " tf, " << clouds.size() << " clouds";
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the wide cloud, if it is delivered
  std::lock_guard<std::mutex> l(m);
  EXPECT_EQ(poses[0].header.stamp.sec, -5);
  EXPECT_EQ(poses[0].header.stamp.nanosec, 999999999u);
  EXPECT_EQ(poses[0].header.frame_id, "map");
  EXPECT_EQ(poses[0].pose.position.z, 3.125);
  EXPECT_EQ(poses[0].pose.orientation.w, 0.9);
  EXPECT_EQ(odoms[0].child_frame_id, "base_link");
  EXPECT_EQ(odoms[0].pose.orientation.z, 1);
  EXPECT_EQ(odoms[0].pose_covariance[35], 17.5);
  EXPECT_EQ(odoms[0].twist_covariance[35], -35);
  EXPECT_EQ(odoms[0].angular.y, -0.2);
  ASSERT_EQ(tfs[0].transforms.size(), 2u);
  EXPECT_EQ(tfs[0].transforms[1].child_frame_id, "c/map");
  EXPECT_EQ(tfs[0].transforms[1].translation.y, -2);
  EXPECT_EQ(tfs[0].transforms[1].rotation.x, 0.5);
  EXPECT_EQ(tfs[0].transforms[0].header.stamp.nanosec, 2u);
  const r2::PointCloud2& got = clouds[0];
  EXPECT_EQ(got.header.frame_id, "lidar");
  EXPECT_EQ(got.fields.size(), 4u);
  EXPECT_EQ(got.fields[3].name, "intensity");
  EXPECT_TRUE(got.is_bigendian);
  EXPECT_EQ(got.data, c.data);
  EXPECT_EQ(got.point_step, 12u);
  if (to == "fastdds") {
    EXPECT_EQ(clouds.size(), 1u) << "the 2000-field cloud reached the callback";
    EXPECT_GE(rx->counters().implausible, 1u);
  } else if (clouds.size() > 1) {
    EXPECT_EQ(r2::decode_xyz(clouds[1]).problem.error, r2::CloudError::too_many_fields);
  }
  EXPECT_EQ(rx->counters().receive_faults, 0u);
}

INSTANTIATE_TEST_SUITE_P(Vendors, Ros2Node2Vendors,
                         ::testing::Values(std::make_tuple("fastdds", "fastdds"), std::make_tuple("cyclonedds", "cyclonedds"),
                                           std::make_tuple("fastdds", "cyclonedds"), std::make_tuple("cyclonedds", "fastdds")),
                         [](const auto& info) { return std::get<0>(info.param) + "_to_" + std::get<1>(info.param); });

TEST(Ros2Node, BadConfigThrows) {
  r2::NodeConfig c;
  c.backend = "opensplice";
  EXPECT_THROW(r2::make_node(c), std::invalid_argument);
  c.backend = "fastdds";
  c.interfaces = {"no-such-interface0"};
  EXPECT_THROW(r2::make_node(c), std::invalid_argument);
}
