// The `framed` process next to a ROS 2 SLAM: framed (config input.source: ros2, a Cyclone
// bridge, FRAME's own topics on Fast DDS) ingests a run a Fast DDS "SLAM" publishes as
// FAST-LIO does, merges with a peer daemon (in this process, Fast DDS), and a late "RViz"
// reads T12 from rt/tf_static within 0.10 m and 0.5 deg; SIGTERM stops it cleanly.
//
// THE NETWORK RULE: loopback only (interfaces: [lo]); domains of this process alone (test_domain.hpp).
#include "test_domain.hpp"
#include "daemon/daemon.hpp"
#include "sim/simulate.hpp"
#include "transport/ros2/keyframes.hpp"
#include "transport/ros2/node.hpp"

#include "test_util.hpp"

#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

extern char** environ;

using namespace frame;
namespace r2 = frame::transport::ros2;
namespace fs = std::filesystem;
using frame::test::eventually;
using frame::test::read_file;

TEST(Ros2Framed, IngestsASlamMergesAndPublishesTfStatic) {
  const std::string framed = std::string(FRAME_BINARY_DIR) + "/daemon/framed";
  if (!fs::exists(framed)) GTEST_SKIP() << framed << " not built";
  if (!r2::have_backend("fastdds") || !r2::have_backend("cyclonedds")) GTEST_SKIP() << "a vendor is not built";
  const fs::path dir = fs::temp_directory_path() / ("frame_ros2_framed_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const int frame_domain = frame::test::claim_domain(0);
  const int ros_domain = frame::test::claim_domain(1);
  const sim::SimOutput sim = sim::simulate(sim::scenario_config("overlap", 7, 120));
  const auto& r1 = sim.robots[0];
  const auto& r2b = sim.robots[1];

  const fs::path cfg = dir / "robot1.yaml", log = dir / "framed.log";
  std::ofstream(cfg) << "robot_id: " << r1.name << "\nstate_dir: " << (dir / "state").string() << "\n"
                     << "network: {backend: fastdds, domain_id: " << frame_domain << ", interfaces: [lo]}\n"
                     << "input: {source: ros2}\n"
                     << "ros2: {enabled: true, backend: cyclonedds, domain_id: " << ros_domain
                     << ", cloud_topic: /cloud_registered, cloud_frame: map, pose_topic: /Odometry,"
                     << " stamp_tolerance_s: 0.01, keyframe_distance_m: 0.9, map_period_s: 0.5}\n"
                     << "daemon: {status_period_s: 0.5, batch_period_s: 0.5, min_keyframes: 100, submap_timeout_s: 3}\n";
  std::vector<std::string> args{framed, "--config", cfg.string()};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = -1;
  ASSERT_EQ(posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  struct Kill {
    pid_t& p;
    ~Kill() {
      if (p > 0) {
        ::kill(p, SIGKILL);
        ::waitpid(p, nullptr, 0);
      }
    }
  } kill_on_exit{pid};

  // The peer, in this process, on FRAME's domain.
  DaemonConfig c2;
  c2.robot_id = r2b.name;
  c2.transport.backend = "fastdds";
  c2.transport.domain_id = frame_domain;
  c2.transport.interfaces = {"lo"};
  c2.transport.participant_name = "framed-" + r2b.name;
  c2.transport.robot_id = r2b.name;
  c2.daemon.status_period_s = 0.5;
  c2.daemon.batch_period_s = 0.5;
  c2.daemon.min_keyframes = 100;
  c2.daemon.submap_timeout_s = 3;
  daemon::Daemon peer(c2, transport::make_transport(c2.transport));
  peer.start();
  for (size_t k = 0; k < r2b.scans.size(); ++k) peer.add_keyframe(r2b.scans[k].points, r2b.poses[k], r2b.times[k]);

  // The SLAM.
  r2::NodeConfig sc;
  sc.backend = "fastdds";
  sc.domain_id = ros_domain;
  sc.interfaces = {"lo"};
  sc.name = "fast_lio";
  auto slam = r2::make_node(sc);
  const r2::Qos best_effort{false, false, 5};
  slam->advertise_cloud("rt/cloud_registered", best_effort);
  slam->advertise_odometry("rt/Odometry", best_effort);
  ASSERT_TRUE(eventually([&] {
    return slam->matched_readers("rt/cloud_registered") >= 1 && slam->matched_readers("rt/Odometry") >= 1;
  }, 20.0)) << read_file(log);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the bridge's side of the match
  for (size_t k = 0; k < r1.scans.size(); ++k) {
    const double t = 2000.0 + 0.1 * static_cast<double>(k);
    r2::PointCloud2 c;
    c.header = {r2::from_seconds(t), "camera_init"};
    c.height = 1;
    c.width = static_cast<uint32_t>(r1.scans[k].points.size());
    c.fields = {{"x", 0, 7, 1}, {"y", 4, 7, 1}, {"z", 8, 7, 1}, {"intensity", 12, 7, 1}};
    c.point_step = 16;
    c.row_step = 16 * c.width;
    c.data.assign(c.row_step, 0);
    const Eigen::Isometry3f T = r1.poses[k].cast<float>();
    for (size_t i = 0; i < r1.scans[k].points.size(); ++i) {
      const Eigen::Vector3f p = T * r1.scans[k].points[i];
      std::memcpy(c.data.data() + 16 * i, p.data(), 12);
    }
    r2::Odometry o;
    o.header = {r2::from_seconds(t), "camera_init"};
    o.child_frame_id = "body";
    o.pose = r2::from_pose(r1.poses[k]);
    slam->publish("rt/Odometry", o);
    slam->publish("rt/cloud_registered", c);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }

  // A late RViz on the ROS domain.
  r2::NodeConfig vc = sc;
  vc.name = "rviz";
  auto rviz = r2::make_node(vc);
  std::mutex m;
  r2::TFMessage tf;
  rviz->subscribe("rt/tf_static", r2::tf_static_qos(), std::function<void(r2::TFMessage&&)>([&](r2::TFMessage&& x) {
                    std::lock_guard<std::mutex> l(m);
                    tf = std::move(x);
                  }));
  const Pose gt = sim::ground_truth_between(sim, 0, 1);
  double te = 1e9, re = 1e9;
  const bool ok = eventually([&] {
    std::lock_guard<std::mutex> l(m);
    for (const auto& t : tf.transforms)
      if (t.header.frame_id == r1.name + "/map" && t.child_frame_id == r2b.name + "/map") {
        Pose T;
        if (r2::to_pose(r2::PoseMsg{t.translation, t.rotation}, T) != r2::PoseError::none) return false;
        te = translation_error(gt, T);
        re = rotation_error_deg(gt, T);
        return te < 0.10 && re < 0.5;
      }
    return false;
  }, 120.0);
  std::printf("framed (cyclone bridge) <- fastdds SLAM: tf t_err %.3f m, r_err %.3f deg\n", te, re);
  EXPECT_TRUE(ok) << "no accurate T12 on rt/tf_static (t_err " << te << ", r_err " << re << ")\n" << read_file(log);

  ::kill(pid, SIGTERM);
  int status = 0;
  const bool exited = eventually([&] { return ::waitpid(pid, &status, WNOHANG) == pid; }, 5.0);
  if (exited) pid = -1;
  EXPECT_TRUE(exited && WIFEXITED(status) && WEXITSTATUS(status) == 0) << read_file(log);
  const std::string text = read_file(log);
  EXPECT_NE(text.find("ros2 bridge: cyclonedds on ROS domain"), std::string::npos) << text;
  peer.stop();
  if (!HasFailure()) fs::remove_all(dir);
}
