// framed next to a ROS 2 SLAM, end to end over real DDS on loopback, in one process:
//   a SLAM stand-in (a ros2::Node with the same ROS 2 IDL) plays robot1's simulated run as
//   FAST-LIO publishes it: /cloud_registered (PointCloud2 in the map frame, x y z intensity
//   plus padding, point_step 32) and /Odometry (nav_msgs/Odometry), both best-effort, 10 Hz
//   clouds and 20 Hz odometry with its own stamps (within the pairing tolerance);
//   robot1's daemon ingests it through its Ros2Bridge; robot2's daemon gets its run through
//   the API; they merge over the in-process FRAME transport;
//   a late "RViz" subscribes to rt/tf_static (reliable, transient-local) and to the map, and
//   the TFMessage must hold robot1/map -> robot2/map within 0.10 m and 0.5 deg of the truth.
// Both vendors, and each vendor's SLAM against the other vendor's bridge (interoperation).
// Malformed clouds (truncated, absurd sizes, no z) and an invalid pose sent over DDS first
// must be counted by reason, and ingestion must go on.
//
// THE NETWORK RULE: every participant is bound to loopback; the ROS domain is this
// process's alone (test_domain.hpp), so that parallel runs do not meet.
#include "daemon/ros2_bridge.hpp"
#include "test_domain.hpp"
#include "sim/simulate.hpp"
#include "transport/ros2/node.hpp"
#include "transport/ros2/pointcloud2.hpp"

#include "test_util.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <mutex>
#include <thread>
#include <tuple>

using namespace frame;
using namespace frame::daemon;
namespace r2 = frame::transport::ros2;
using frame::test::eventually;

namespace {

int ros_domain(int k) { return frame::test::claim_domain(k); }
int inproc_domain() {
  static std::atomic<int> d{500};
  return d++;
}

DaemonConfig daemon_config(const std::string& id, int inproc) {
  DaemonConfig c;
  c.robot_id = id;
  c.transport.backend = "inproc";
  c.transport.domain_id = inproc;
  c.daemon.status_period_s = 0.1;
  c.daemon.batch_period_s = 0.1;
  c.daemon.batch_size = 10;
  c.daemon.peer_timeout_s = 5.0;
  c.daemon.submap_timeout_s = 2.0;
  c.daemon.min_keyframes = 100;
  return c;
}

// FAST-LIO's PointXYZINormal-like layout: x y z at 0 4 8, intensity at 12, 16 bytes of
// normal and curvature after: point_step 32.
r2::PointCloud2 fastlio_cloud(const Cloud& map_points, double stamp) {
  r2::PointCloud2 c;
  c.header.stamp = r2::from_seconds(stamp);
  c.header.frame_id = "camera_init";
  c.height = 1;
  c.width = static_cast<uint32_t>(map_points.size());
  c.fields = {{"x", 0, 7, 1}, {"y", 4, 7, 1}, {"z", 8, 7, 1}, {"intensity", 12, 7, 1}, {"curvature", 28, 7, 1}};
  c.point_step = 32;
  c.row_step = 32 * c.width;
  c.data.assign(c.row_step, 0);
  for (size_t i = 0; i < map_points.size(); ++i) std::memcpy(c.data.data() + 32 * i, map_points[i].data(), 12);
  c.is_dense = true;
  return c;
}

r2::Odometry odometry(const Pose& T, double stamp) {
  r2::Odometry o;
  o.header.stamp = r2::from_seconds(stamp);
  o.header.frame_id = "camera_init";
  o.child_frame_id = "body";
  o.pose = r2::from_pose(T);
  return o;
}

Pose pose_of(const r2::TransformStamped& t) {
  r2::PoseMsg m{t.translation, t.rotation};
  Pose T;
  EXPECT_EQ(r2::to_pose(m, T), r2::PoseError::none);
  return T;
}

const sim::SimOutput& simulation() {
  static const sim::SimOutput s = [] {
    sim::SimConfig c = sim::scenario_config("overlap", 7, 120);
    return sim::simulate(c);
  }();
  return s;
}

}  // namespace

class Ros2Bridge2Vendors : public ::testing::TestWithParam<std::tuple<std::string, std::string>> {};

TEST_P(Ros2Bridge2Vendors, SlamFeedsFramedAndTfStaticHoldsT12) {
  const auto [slam_vendor, bridge_vendor] = GetParam();
  if (!r2::have_backend(slam_vendor) || !r2::have_backend(bridge_vendor)) GTEST_SKIP() << "backend not built";
  const sim::SimOutput& sim = simulation();
  ASSERT_EQ(sim.robots.size(), 2u);
  const int ros = ros_domain(slam_vendor.size() * 3 + bridge_vendor.size());
  const int inproc = inproc_domain();

  DaemonConfig c1 = daemon_config(sim.robots[0].name, inproc);
  c1.input.source = "ros2";
  c1.ros2.enabled = true;
  c1.ros2.backend = bridge_vendor;
  c1.ros2.domain_id = ros;
  c1.ros2.cloud_frame = "map";
  c1.ros2.stamp_tolerance_s = 0.01;
  c1.ros2.keyframe_distance_m = 0.9;  // the run's scans are 1 m apart: each is a keyframe
  c1.ros2.map_period_s = 0.5;
  DaemonConfig c2 = daemon_config(sim.robots[1].name, inproc);
  Daemon d1(c1, transport::make_transport(c1.transport));
  Daemon d2(c2, transport::make_transport(c2.transport));
  d1.start();
  d2.start();
  Ros2Bridge bridge(d1, c1);
  bridge.start();

  r2::NodeConfig sc;
  sc.backend = slam_vendor;
  sc.domain_id = ros;
  sc.name = "fast_lio";
  auto slam = r2::make_node(sc);
  const r2::Qos best_effort{false, false, 5};
  slam->advertise_cloud("rt/cloud_registered", best_effort);
  slam->advertise_odometry("rt/Odometry", best_effort);
  ASSERT_TRUE(eventually([&] {
    return slam->matched_readers("rt/cloud_registered") >= 1 && slam->matched_readers("rt/Odometry") >= 1;
  }, 10.0)) << "the bridge's readers never matched the SLAM's best-effort writers";

  // Hostile first: each paired with a valid pose, each must be refused with its reason.
  // Sent again until counted: the SLAM's writer may match before the bridge's reader does
  // (volatile: what is written before that is not delivered).
  const auto& rb = sim.robots[0];
  const double t0 = 1000.0;
  r2::PointCloud2 truncated = fastlio_cloud(Cloud(100, Eigen::Vector3f(1, 2, 3)), t0 - 3);
  truncated.data.resize(truncated.data.size() - 7);
  r2::PointCloud2 absurd = fastlio_cloud(Cloud(4, Eigen::Vector3f(1, 2, 3)), t0 - 2);
  absurd.width = 0xFFFFFFFFu;
  absurd.height = 0xFFFFFFFFu;
  r2::PointCloud2 no_z = fastlio_cloud(Cloud(10, Eigen::Vector3f(1, 2, 3)), t0 - 1);
  no_z.fields.erase(no_z.fields.begin() + 2);
  r2::Odometry bad = odometry(rb.poses[0], t0 - 0.5);
  bad.pose.orientation = {0, 0, 0, 0};
  auto counted = [&] {
    const auto s = bridge.stats();
    return s.cloud_error(r2::CloudError::data_too_short) >= 1 && s.cloud_error(r2::CloudError::too_many_points) >= 1 &&
           s.cloud_error(r2::CloudError::missing_field) >= 1 &&
           s.pose_errors[static_cast<size_t>(r2::PoseError::bad_quaternion)] >= 1;
  };
  for (int attempt = 0; attempt < 20 && !counted(); ++attempt) {
    int i = 3;
    for (const auto* c : {&truncated, &absurd, &no_z}) {
      slam->publish("rt/Odometry", odometry(rb.poses[0], t0 - i--));
      slam->publish("rt/cloud_registered", *c);
      std::this_thread::sleep_for(std::chrono::milliseconds(30));
    }
    slam->publish("rt/Odometry", bad);
    eventually(counted, 0.5);
  }
  ASSERT_TRUE(counted()) << "the malformed samples were not all counted by reason";
  EXPECT_EQ(bridge.stats().keyframes, 0u);

  // The run: odometry at 20 Hz (one sample 4 ms after each cloud's stamp, one between),
  // clouds at 10 Hz, registered in the map frame.
  const size_t n = rb.scans.size();
  for (size_t k = 0; k < n; ++k) {
    const double t = t0 + 0.1 * static_cast<double>(k);
    const Pose& T = rb.poses[k];
    Cloud map_pts;
    map_pts.reserve(rb.scans[k].points.size());
    const Eigen::Isometry3f Tf = T.cast<float>();
    for (const auto& p : rb.scans[k].points) map_pts.push_back(Tf * p);
    slam->publish("rt/Odometry", odometry(T, t + 0.004));
    slam->publish("rt/cloud_registered", fastlio_cloud(map_pts, t));
    if (k + 1 < n) slam->publish("rt/Odometry", odometry(T, t + 0.05));  // mid-way: pairs with nothing
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  // Robot 2 through the API, all at once.
  for (size_t k = 0; k < sim.robots[1].scans.size(); ++k)
    d2.add_keyframe(sim.robots[1].scans[k].points, sim.robots[1].poses[k], sim.robots[1].times[k]);

  // Through the worker (milliseconds a cloud); best-effort may have lost one or two.
  eventually([&] { return bridge.stats().keyframes >= n; }, 5.0);
  const Ros2BridgeStats s = bridge.stats();
  std::printf("[%s -> %s] clouds %llu, poses %llu, paired %llu, keyframes %llu, no_pose %llu, queue_full %llu\n",
              slam_vendor.c_str(), bridge_vendor.c_str(), (unsigned long long)s.clouds_received,
              (unsigned long long)s.poses_received, (unsigned long long)s.paired, (unsigned long long)s.keyframes,
              (unsigned long long)s.no_pose, (unsigned long long)s.queue_full);
  // Best-effort over loopback may lose a sample; nearly all must arrive and be used.
  EXPECT_GE(s.keyframes, n - 3);
  EXPECT_EQ(s.rejected, 0u);
  EXPECT_EQ(s.receive_faults, 0u);

  // Merged, accurately.
  const Pose gt = sim::ground_truth_between(sim, 0, 1);
  ASSERT_TRUE(eventually([&] {
    for (const auto& r : d1.results())
      if (r.peer_id == sim.robots[1].name && r.status == "merged") return true;
    return false;
  }, 90.0)) << "robot1 did not merge with robot2";

  // A late RViz: transient-local brings the static transforms.
  r2::NodeConfig vc;
  vc.backend = slam_vendor;
  vc.domain_id = ros;
  vc.name = "rviz";
  auto rviz = r2::make_node(vc);
  std::mutex m;
  r2::TFMessage tf;
  r2::PointCloud2 map;
  int tf_count = 0, map_count = 0;
  rviz->subscribe("rt/tf_static", r2::tf_static_qos(), std::function<void(r2::TFMessage&&)>([&](r2::TFMessage&& x) {
                    std::lock_guard<std::mutex> l(m);
                    tf = std::move(x);
                    ++tf_count;
                  }));
  rviz->subscribe("rt/frame/map", r2::Qos{false, false, 1}, std::function<void(r2::PointCloud2&&)>([&](r2::PointCloud2&& x) {
                    std::lock_guard<std::mutex> l(m);
                    map = std::move(x);
                    ++map_count;
                  }));
  ASSERT_TRUE(eventually([&] {
    std::lock_guard<std::mutex> l(m);
    return tf_count > 0 && map_count > 0;
  }, 15.0)) << "tf_static " << tf_count << ", map " << map_count;
  std::lock_guard<std::mutex> l(m);
  ASSERT_EQ(tf.transforms.size(), 1u);
  const auto& t = tf.transforms[0];
  EXPECT_EQ(t.header.frame_id, sim.robots[0].name + "/map");
  EXPECT_EQ(t.child_frame_id, sim.robots[1].name + "/map");
  const Pose T = pose_of(t);
  std::printf("[%s -> %s] tf %s -> %s: t_err %.3f m, r_err %.3f deg\n", slam_vendor.c_str(), bridge_vendor.c_str(),
              t.header.frame_id.c_str(), t.child_frame_id.c_str(), translation_error(gt, T), rotation_error_deg(gt, T));
  EXPECT_LT(translation_error(gt, T), 0.10);
  EXPECT_LT(rotation_error_deg(gt, T), 0.5);
  // The map: robot1's, in its map frame, readable by the same decoder.
  EXPECT_EQ(map.header.frame_id, sim.robots[0].name + "/map");
  const r2::DecodedCloud dm = r2::decode_xyz(map);
  ASSERT_TRUE(dm.problem.ok()) << r2::to_string(dm.problem.error);
  EXPECT_GT(dm.points.size(), 1000u);

  bridge.stop();
  d1.stop();
  d2.stop();
}

INSTANTIATE_TEST_SUITE_P(Vendors, Ros2Bridge2Vendors,
                         ::testing::Values(std::make_tuple("fastdds", "fastdds"), std::make_tuple("cyclonedds", "cyclonedds"),
                                           std::make_tuple("fastdds", "cyclonedds"), std::make_tuple("cyclonedds", "fastdds")),
                         [](const auto& info) { return std::get<0>(info.param) + "_to_" + std::get<1>(info.param); });

// The names a ROS 2 node sees: rmw's "rt/" topics and rosidl's DDS type names, as each
// vendor's generated code registers them.
TEST(Ros2Names, TypeNamesAreRos2s) {
  const std::vector<std::string> ros2 = {"sensor_msgs::msg::dds_::PointCloud2_", "nav_msgs::msg::dds_::Odometry_",
                                         "geometry_msgs::msg::dds_::PoseStamped_", "tf2_msgs::msg::dds_::TFMessage_"};
  int vendors = 0;
  for (const std::string b : {"fastdds", "cyclonedds"}) {
    if (!r2::have_backend(b)) continue;
    ++vendors;
    EXPECT_EQ(r2::registered_type_names(b), ros2) << b;
  }
  EXPECT_EQ(vendors, 2) << "both vendors are expected in this build";
  EXPECT_EQ(std::string(r2::kTypePointCloud2), ros2[0]);
  EXPECT_EQ(std::string(r2::kTypeTFMessage), ros2[3]);
  EXPECT_THROW(r2::registered_type_names("opensplice"), std::invalid_argument);
}

TEST(Ros2Names, TfOfResults) {
  Ros2Config c;
  transport::MergeResultMsg r;
  r.robot_id = "a";
  r.peer_id = "b";
  r.status = "merged";
  r.T_own_peer = {0, -1, 0, 5, 1, 0, 0, -2, 0, 0, 1, 0.5};  // 90 deg about z, t = (5, -2, 0.5)
  r.stamp = 12.5;
  transport::MergeResultMsg none = r;
  none.peer_id = "c";
  none.status = "no_overlap";
  const r2::TFMessage m = tf_of({r, none}, c, "a");
  ASSERT_EQ(m.transforms.size(), 1u);
  EXPECT_EQ(m.transforms[0].header.frame_id, "a/map");
  EXPECT_EQ(m.transforms[0].child_frame_id, "b/map");
  EXPECT_EQ(m.transforms[0].header.stamp.sec, 12);
  EXPECT_EQ(m.transforms[0].header.stamp.nanosec, 500000000u);
  EXPECT_NEAR(m.transforms[0].translation.x, 5, 1e-12);
  EXPECT_NEAR(m.transforms[0].rotation.z, std::sqrt(0.5), 1e-12);
  c.map_frame = "map_{robot}";
  c.peer_map_frame = "{robot}_sees_{peer}";
  EXPECT_EQ(tf_of({r}, c, "a").transforms[0].child_frame_id, "a_sees_b");
  EXPECT_EQ(expand_frame("{robot}/{peer}/{robot}", "x", "y"), "x/y/x");
}
