// The multi-process swarm test: real `framed` processes on loopback DDS (two on Fast DDS,
// one on Cyclone DDS: the vendors interoperate over RTPS), each replaying one simulated
// robot's sequence (different LiDARs). Every daemon must publish a T12 for every peer
// within the time budget, each within 0.10 m and 0.5 deg of the ground truth. Also: the
// real BALM split (when ../shared/data is present), and a robot that joins late.
// Reports bytes per merge (descriptor sets + spheres) and each daemon's CPU and memory.
//
// THE NETWORK RULE: every participant here is bound to loopback (interfaces: [lo]) and the
// domain id is derived from the pid, so that parallel runs do not meet.
#include "test_domain.hpp"
#include "core/io/sequence.hpp"
#include "sim/simulate.hpp"
#include "swarm_harness.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <thread>

namespace fs = std::filesystem;
using frame::Pose;
using json = nlohmann::json;
using namespace frame::test::swarm;

namespace {

// BALM's reference is odometry quality (scans taken standing still agree to ~2 cm, the
// world frame is level to ~3 deg): the tolerance of tests/test_merge_balm.cpp.
const Tolerance kBalm{0.20, 1.0};

// A domain of this process alone (test_domain.hpp), one per case.
int test_domain(int case_index) { return frame::test::claim_domain(case_index); }

class Swarm : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(framed_path())) GTEST_SKIP() << framed_path() << " not built";
    dir_ = fs::temp_directory_path() / ("frame_swarm_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
    else std::printf("logs kept in %s\n", dir_.c_str());
  }

  // Three robots, different LiDARs, consecutive ones sharing part of their route.
  std::map<std::string, Pose> simulate3(int keyframes, uint64_t seed) {
    frame::sim::SimConfig c;
    c.robots = 3;
    c.keyframes = keyframes;
    c.seed = seed;
    c.sensors = {"vlp16", "os1-64", "vlp16-hires"};
    c.overlap = 0.4;
    const auto sim = frame::sim::plan_simulation(c);
    frame::sim::write_simulation(sim, (dir_ / "sim").string());
    return frame::sim::read_ground_truth((dir_ / "sim").string());
  }
  fs::path dir_;
};

}  // namespace

// The mine's identical cross-cuts once made this publish robot3 <- robot1 off by 152 m /
// 178 deg, backed by shifted candidates that agreed: verification now checks the fit at the
// scale of the wall's roughness (verify.max_surface_rms_m), which no look-alike repeats.
TEST_F(Swarm, ThreeDaemonsFastDdsAndCyclone) {
  const auto T_world = simulate3(120, 13);
  const std::vector<std::string> ids{"robot1", "robot2", "robot3"};
  const std::vector<std::string> vendors{"fastdds", "fastdds", "cyclonedds"};
  std::vector<std::unique_ptr<Framed>> ds;
  for (int i = 0; i < 3; ++i)
    ds.push_back(std::make_unique<Framed>(RobotSpec{ids[i], vendors[i], (dir_ / "sim" / ids[i]).string()},
                                          test_domain(0), dir_, 20.0, 30));
  const bool ok = wait_for_all(ds, T_world, 80.0, ids);
  EXPECT_TRUE(ok) << "not every daemon published an accurate T12 for every peer in time";
  check_and_stop(ds, T_world, ids, "sim");
}

TEST_F(Swarm, LateJoinerStillMerges) {
  const auto T_world = simulate3(120, 13);
  const std::vector<std::string> ids{"robot1", "robot2", "robot3"};
  std::vector<std::unique_ptr<Framed>> ds;
  ds.push_back(std::make_unique<Framed>(RobotSpec{"robot1", "fastdds", (dir_ / "sim/robot1").string()},
                                        test_domain(1), dir_, 20.0, 20));
  ds.push_back(std::make_unique<Framed>(RobotSpec{"robot2", "cyclonedds", (dir_ / "sim/robot2").string()},
                                        test_domain(1), dir_, 20.0, 20));
  // The first two run until their replays are over (descriptors all published) ...
  const double t0 = steady();
  while (steady() - t0 < 30.0) {
    const json a = ds[0]->state(), b = ds[1]->state();
    if (a.is_object() && b.is_object() && a["keyframes"] == 120 && b["keyframes"] == 120) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
  }
  std::this_thread::sleep_for(std::chrono::seconds(2));
  // ... then robot3 joins: the transient-local descriptor sets reach it all the same.
  ds.push_back(std::make_unique<Framed>(RobotSpec{"robot3", "fastdds", (dir_ / "sim/robot3").string()},
                                        test_domain(1), dir_, 20.0, 20));
  const bool ok = wait_for_all(ds, T_world, 70.0, ids);
  EXPECT_TRUE(ok) << "the late joiner did not merge with everyone in time";
  check_and_stop(ds, T_world, ids, "late");
}

// The real BALM split: A = scans 0-114, B = 115-176 (see ../shared/data/README.md), each in
// its own gravity-aligned frame; B's frame also moved by an unknown yaw and translation.
TEST_F(Swarm, RealBalmSplit) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const frame::Sequence seq = frame::open_sequence(frame::test::data_path("balm"));
  ASSERT_GE(seq.size(), 177u);
  Pose extra = Pose::Identity();
  extra.linear() = frame::Rz(100.0 * M_PI / 180.0);
  extra.translation() = Eigen::Vector3d(25.0, -12.0, 1.5);
  auto make_robot = [&](const std::string& name, size_t first, size_t last, const Pose& applied) {
    const fs::path d = dir_ / name;
    fs::create_directories(d / "velodyne");
    const Pose L = frame::leveled_frame(seq.poses[first]);
    std::ofstream poses(d / "poses.txt");
    for (size_t k = first; k < last; ++k) {
      poses << frame::format_pose_line(applied * L.inverse() * seq.poses[k]) << "\n";
      char name_buf[32];
      std::snprintf(name_buf, sizeof name_buf, "%06zu.bin", k - first);
      fs::create_symlink(fs::absolute(seq.scans[k]), d / "velodyne" / name_buf);
    }
    return L;
  };
  const Pose LA = make_robot("A", 0, 115, Pose::Identity());
  const Pose LB = make_robot("B", 115, 177, extra.inverse());
  // p_A = inv(LA) * p_world, p_B = extra^-1 * inv(LB) * p_world  ->  T_A_B = inv(LA) * LB * extra
  std::map<std::string, Pose> T_world{{"A", LA}, {"B", LB * extra}};
  const std::vector<std::string> ids{"A", "B"};
  std::vector<std::unique_ptr<Framed>> ds;
  ds.push_back(std::make_unique<Framed>(RobotSpec{"A", "fastdds", (dir_ / "A").string()}, test_domain(2), dir_, 20.0, 20));
  ds.push_back(std::make_unique<Framed>(RobotSpec{"B", "cyclonedds", (dir_ / "B").string()}, test_domain(2), dir_, 20.0, 20));
  const bool ok = wait_for_all(ds, T_world, 50.0, ids, kBalm);
  EXPECT_TRUE(ok) << "the BALM halves did not merge in time";
  check_and_stop(ds, T_world, ids, "balm", kBalm);
}
