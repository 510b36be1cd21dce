// The simulator's output: valid sequence directories, self-consistent ground truth, the
// path modes the merge tests need, and the CLI's handling of bad options.
#include "core/io/sequence.hpp"
#include "daemon/commands.hpp"
#include "sim/simulate.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <unordered_map>

namespace fs = std::filesystem;

namespace frame::sim {
namespace {

std::string temp_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("frame_test_sim_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

SimConfig quick(int robots, int keyframes) {
  SimConfig c;
  c.world.length_m = 800;
  c.robots = robots;
  c.keyframes = keyframes;
  c.keyframe_spacing_m = 1.0;
  c.hres_deg = 1.0;  // light scans: these tests check geometry, not density
  c.seed = 21;
  return c;
}

// Robot r's scans in the world frame (exact poses), every `stride`-th point.
Cloud world_points(const SimOutput& s, size_t r, size_t stride = 1) {
  Cloud out;
  const SimRobot& rb = s.robots[r];
  for (size_t k = 0; k < rb.scans.size(); ++k) {
    const Eigen::Isometry3f T = rb.T_world_sensor(k).cast<float>();
    for (size_t i = 0; i < rb.scans[k].points.size(); i += stride) out.push_back(T * rb.scans[k].points[i]);
  }
  return out;
}

// Points hashed in 0.5 m cells; distance from a query to the local plane of its neighbours.
struct PlaneIndex {
  std::unordered_map<long long, std::vector<Eigen::Vector3f>> cells;
  static long long key(const Eigen::Vector3f& p, int dx = 0, int dy = 0, int dz = 0) {
    const long long x = static_cast<long long>(std::floor(p.x() / 0.5f)) + dx + (1 << 20);
    const long long y = static_cast<long long>(std::floor(p.y() / 0.5f)) + dy + (1 << 20);
    const long long z = static_cast<long long>(std::floor(p.z() / 0.5f)) + dz + (1 << 20);
    return (x << 42) | (y << 21) | z;
  }
  explicit PlaneIndex(const Cloud& pts) {
    for (const auto& p : pts) cells[key(p)].push_back(p);
  }
  // < 0 when fewer than 8 neighbours lie within 0.4 m.
  double plane_distance(const Eigen::Vector3f& q) const {
    std::vector<Eigen::Vector3d> nb;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = cells.find(key(q, dx, dy, dz));
          if (it == cells.end()) continue;
          for (const auto& p : it->second)
            if ((p - q).norm() < 0.4f) nb.push_back(p.cast<double>());
        }
    if (nb.size() < 8) return -1;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : nb) mean += p;
    mean /= nb.size();
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (const auto& p : nb) C += (p - mean) * (p - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    return std::abs(es.eigenvectors().col(0).dot(q.cast<double>() - mean));
  }
};

// Fraction of b's points that lie on a surface a also saw, and their median distance to it.
std::pair<double, double> shared_surface(const Cloud& a, const Cloud& b) {
  const PlaneIndex index(a);
  std::vector<double> d;
  for (const auto& q : b) {
    const double x = index.plane_distance(q);
    if (x >= 0) d.push_back(x);
  }
  if (d.empty()) return {0.0, 1e9};
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return {static_cast<double>(d.size()) / b.size(), d[d.size() / 2]};
}

TEST(SimOutput, WritesSequencesTheReaderAccepts) {
  SimConfig c = quick(2, 8);
  c.sensors = {"vlp16", "os1-64"};
  c.drift = 0.01;
  const SimOutput s = simulate(c);
  const std::string dir = temp_dir("write");
  write_simulation(s, dir);
  ASSERT_TRUE(fs::exists(dir + "/ground_truth.yaml"));
  const auto gt = read_ground_truth(dir);
  ASSERT_EQ(gt.size(), 2u);
  for (size_t r = 0; r < 2; ++r) {
    const SimRobot& rb = s.robots[r];
    EXPECT_EQ(rb.name, "robot" + std::to_string(r + 1));
    EXPECT_TRUE(gt.at(rb.name).isApprox(rb.T_world_robot, 1e-7));
    const Sequence seq = open_sequence(dir + "/" + rb.name);
    ASSERT_EQ(seq.size(), 8u);
    EXPECT_EQ(seq.times.size(), 8u);
    ASSERT_TRUE(seq.has_sensor_yaml);
    EXPECT_EQ(seq.sensor.beams, rb.lidar.beams);
    EXPECT_DOUBLE_EQ(seq.sensor.vfov_min_deg, rb.lidar.vfov_min_deg);
    EXPECT_DOUBLE_EQ(seq.sensor.vfov_max_deg, rb.lidar.vfov_max_deg);
    EXPECT_DOUBLE_EQ(seq.sensor.max_range_m, rb.lidar.max_range_m);
    EXPECT_TRUE(fs::exists(dir + "/" + rb.name + "/velodyne/000007.bin"));
    EXPECT_TRUE(fs::exists(dir + "/" + rb.name + "/poses_gt.txt"));
    for (size_t k = 0; k < seq.size(); ++k) {
      EXPECT_TRUE(seq.poses[k].isApprox(rb.poses[k], 1e-6)) << k;
      const Cloud scan = load_scan(seq, k);
      ASSERT_EQ(scan.size(), rb.scans[k].points.size());
      EXPECT_EQ(scan[0], rb.scans[k].points[0]);
    }
    // Drift changes the written poses, never the first one.
    EXPECT_TRUE(seq.poses[0].isApprox(rb.poses_gt[0], 1e-7));
    EXPECT_FALSE(rb.poses.back().isApprox(rb.poses_gt.back(), 1e-6));
  }
  std::ifstream y(dir + "/ground_truth.yaml");
  const std::string text((std::istreambuf_iterator<char>(y)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("seed: 21"), std::string::npos);
  EXPECT_NE(text.find("type: mine"), std::string::npos);
  // Every file reached its name: no temporary file is left behind.
  for (const auto& e : fs::recursive_directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  fs::remove_all(dir);
}

// A run whose ground truth cannot be written throws, naming the path, and leaves no ground
// truth a reader would take for a complete run.
TEST(SimOutput, AFailedGroundTruthWriteThrowsAndLeavesNone) {
  const SimConfig c = quick(1, 2);
  const std::string dir = temp_dir("gt_fails");
  fs::create_directories(dir + "/ground_truth.yaml/occupied");  // a directory where the file goes
  try {
    write_simulation(simulate(c), dir);
    ADD_FAILURE() << "write_simulation did not throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("ground_truth.yaml"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::is_regular_file(dir + "/ground_truth.yaml"));
  EXPECT_THROW(read_ground_truth(dir), std::runtime_error);
  fs::remove_all(dir);
}

TEST(SimOutput, WritingTwiceGivesIdenticalFiles) {
  const SimConfig c = quick(1, 4);
  const std::string a = temp_dir("twice_a"), b = temp_dir("twice_b");
  write_simulation(plan_simulation(c), a);  // scans rendered while writing
  write_simulation(simulate(c), b);         // scans rendered beforehand
  for (const char* f : {"ground_truth.yaml", "robot1/poses.txt", "robot1/velodyne/000003.bin", "robot1/sensor.yaml"}) {
    std::ifstream fa(a + "/" + f, std::ios::binary), fb(b + "/" + f, std::ios::binary);
    const std::string sa((std::istreambuf_iterator<char>(fa)), {}), sb((std::istreambuf_iterator<char>(fb)), {});
    EXPECT_FALSE(sa.empty()) << f;
    EXPECT_EQ(sa, sb) << f;
  }
  fs::remove_all(a);
  fs::remove_all(b);
}

TEST(SimGroundTruth, ScanPointsLieOnTheWorldsWalls) {
  const SimOutput s = simulate(quick(2, 6));
  for (size_t r = 0; r < 2; ++r) {
    const Cloud pts = world_points(s, r, 7);
    size_t on = 0;
    for (const auto& p : pts) on += std::abs(clearance(s.world, p.cast<double>())) < 0.08;
    EXPECT_GT(on, 0.97 * pts.size()) << "robot " << r;
  }
}

TEST(SimGroundTruth, TwoRobotsSeeTheSameWallAtTheSamePlace) {
  SimConfig c = quick(2, 40);
  c.overlap = 0.6;
  c.platforms = {"ground", "aerial"};
  c.sensors = {"vlp16", "vlp16-hires"};
  const SimOutput s = simulate(c);
  const Cloud a = world_points(s, 0), b = world_points(s, 1, 5);
  const auto [shared, median] = shared_surface(a, b);
  EXPECT_GT(shared, 0.3);
  EXPECT_LT(median, 0.03);  // ~ the 1.5 cm range noise
  // The same check with robot 2 put 0.3 m off: clearly worse, so the check has teeth.
  Cloud moved = b;
  for (auto& p : moved) p += Eigen::Vector3f(0.3f, 0.0f, 0.2f);
  EXPECT_GT(shared_surface(a, moved).second, 2 * median + 0.03);
}

TEST(SimModes, ParallelPathsShareNoPointButSeeTheSamePlace) {
  SimConfig c = quick(2, 40);
  c.mode = PathMode::Parallel;
  c.parallel_separation_m = 4.0;
  c.platforms = {"ground"};
  const SimOutput s = simulate(c);
  EXPECT_GT(trajectory_distance(s, 0, 1), 2.0);
  const auto [shared, median] = shared_surface(world_points(s, 0), world_points(s, 1, 5));
  EXPECT_GT(shared, 0.3);
  EXPECT_LT(median, 0.03);
}

TEST(SimModes, GalleryRobotLooksIntoTheMainDrift) {
  SimConfig c = quick(2, 30);
  c.world.length_m = 1500;
  c.mode = PathMode::Gallery;
  c.keyframes = 30;
  c.gallery_standoff_m = 3.0;
  const SimOutput s = simulate(c);
  EXPECT_GT(trajectory_distance(s, 0, 1), 3.0);
  const auto [shared, median] = shared_surface(world_points(s, 0), world_points(s, 1, 3));
  EXPECT_GT(shared, 0.02);
  EXPECT_LT(median, 0.05);
}

TEST(SimModes, DisjointRobotsNeverSeeTheSameWall) {
  SimConfig c = quick(2, 30);
  c.world.length_m = 2500;
  c.mode = PathMode::Disjoint;
  c.max_range_m = 30;
  const SimOutput s = simulate(c);
  EXPECT_GT(trajectory_distance(s, 0, 1), 60.0);
  EXPECT_LT(shared_surface(world_points(s, 0), world_points(s, 1, 3)).first, 0.001);
}

TEST(SimModes, OppositeRobotsFaceEachOtherOnAStraightDrift) {
  SimConfig c = quick(2, 40);
  c.mode = PathMode::Parallel;
  c.opposite = true;
  c.world.main_turn_deg = 0;
  c.platforms = {"ground"};
  const SimOutput s = plan_simulation(c);
  const Pose T = ground_truth_between(s, 0, 1);
  const double yaw = std::atan2(T.linear()(1, 0), T.linear()(0, 0)) * 180 / M_PI;
  EXPECT_GT(std::abs(yaw), 170.0);
}

TEST(SimModes, FourRobotsForARecursiveMerge) {
  SimConfig c = quick(4, 20);
  c.overlap = 0.4;
  c.sensors = {"vlp16", "vlp16-hires", "os1-64", "os0-128"};
  c.platforms = {"ground", "aerial", "aerial", "ground"};
  const SimOutput s = plan_simulation(c);
  ASSERT_EQ(s.robots.size(), 4u);
  for (size_t i = 0; i + 1 < 4; ++i) EXPECT_LT(trajectory_distance(s, i, i + 1), 2.5);
  EXPECT_EQ(s.robots[3].lidar.beams, 128);
}

TEST(SimMaps, DenseMapsForScaleBenchmarks) {
  const SimOutput s = plan_simulation(quick(1, 30));
  const Cloud world = sample_world_surface(s.world, 20000, 1);
  ASSERT_EQ(world.size(), 20000u);
  size_t on = 0;
  for (const auto& p : world) on += std::abs(clearance(s.world, p.cast<double>())) < 0.05;
  EXPECT_GT(on, 0.99 * world.size());
  const Cloud map = sample_robot_map(s, 0, 10000, 20.0, 2);
  ASSERT_EQ(map.size(), 10000u);
  // In the robot's map frame: near its own trajectory.
  size_t near = 0;
  for (const auto& p : map)
    for (const auto& T : s.robots[0].poses_gt)
      if ((p.cast<double>() - T.translation()).norm() < 20.5) {
        ++near;
        break;
      }
  EXPECT_GT(near, 0.99 * map.size());
}

// Runs `frame simulate ARGS` in-process the way frame_cli.cpp does; returns the exit code.
int run_cli(std::vector<std::string> args, std::string* err) {
  CLI::App app{"test"};
  cli::Status status;
  cli::add_simulate_command(app, status);
  args.insert(args.begin(), "simulate");
  std::vector<const char*> argv{"frame"};
  for (const auto& a : args) argv.push_back(a.c_str());
  testing::internal::CaptureStderr();
  testing::internal::CaptureStdout();
  int rc;
  try {
    app.parse(static_cast<int>(argv.size()), argv.data());
    rc = status.exit_code;
  } catch (const CLI::ParseError& e) {
    rc = app.exit(e) == 0 ? 0 : 2;
  }
  *err = testing::internal::GetCapturedStderr();
  testing::internal::GetCapturedStdout();
  return rc;
}

TEST(SimCli, BadOptionsExit2WithAMessage) {
  const std::string dir = temp_dir("cli_bad");
  std::string err;
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--out", dir, "--sensors", "vlp32"}, "vlp32"},
      {{"--out", dir, "--world", "ocean"}, "ocean"},
      {{"--out", dir, "--robots", "0"}, "robots"},
      {{"--out", dir, "--overlap", "1.5"}, "overlap"},
      {{"--out", dir, "--platforms", "ground,boat"}, "boat"},
      {{"--out", dir, "--mode", "sideways"}, "sideways"},
      {{"--out", dir, "--keyframes", "many"}, "keyframes"},
      {{"--robots", "2"}, "out"},
      {{"--out", dir, "--bogus"}, "bogus"},
  };
  for (const auto& [args, word] : cases) {
    EXPECT_EQ(run_cli(args, &err), 2) << args.back();
    EXPECT_NE(err.find(word), std::string::npos) << "stderr: " << err;
  }
  EXPECT_FALSE(fs::exists(dir + "/ground_truth.yaml"));
}

TEST(SimCli, WritesARun) {
  const std::string dir = temp_dir("cli_ok");
  std::string err;
  EXPECT_EQ(run_cli({"--world", "corridors", "--robots", "2", "--sensors", "vlp16,os1-64", "--keyframes", "3",
                     "--hres", "2", "--seed", "5", "--length", "400", "--out", dir},
                    &err),
            0)
      << err;
  EXPECT_TRUE(fs::exists(dir + "/ground_truth.yaml"));
  EXPECT_TRUE(fs::exists(dir + "/robot2/velodyne/000002.bin"));
  EXPECT_EQ(open_sequence(dir + "/robot2").sensor.beams, 64);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace frame::sim

namespace frame::sim {
namespace {

TEST(SimScenarios, EveryScenarioPlans) {
  for (const char* name : {"overlap", "opposite", "parallel", "gallery", "team4", "disjoint"}) {
    const SimOutput s = plan_simulation(scenario_config(name, 7, 120));
    ASSERT_GE(s.robots.size(), 2u) << name;
    const double d01 = trajectory_distance(s, 0, 1);
    const std::string n = name;
    const double lo = n == "parallel" ? 2.0 : n == "gallery" ? 3.0 : n == "disjoint" ? 80.0 : 0.0;
    const double hi = (n == "overlap" || n == "team4" || n == "opposite") ? 1.0 : 1e18;
    EXPECT_GT(d01, lo) << name;
    EXPECT_LT(d01, hi) << name;
    if (n == "opposite") {
      const Pose T = ground_truth_between(s, 0, 1);
      EXPECT_GT(std::abs(std::atan2(T.linear()(1, 0), T.linear()(0, 0))) * 180 / M_PI, 170.0);
    }
  }
  EXPECT_THROW(scenario_config("nope"), std::invalid_argument);
}

}  // namespace
}  // namespace frame::sim

namespace frame::sim {
namespace {

TEST(SimCli, HelpDocumentsEveryOption) {
  CLI::App app{"test"};
  cli::Status status;
  cli::add_simulate_command(app, status);
  const char* argv[] = {"frame", "simulate", "--help"};
  testing::internal::CaptureStdout();
  try {
    app.parse(3, argv);
  } catch (const CLI::ParseError& e) {
    EXPECT_EQ(app.exit(e), 0);
  }
  const std::string help = testing::internal::GetCapturedStdout();
  for (const char* opt : {"--out", "--world", "--length", "--seed", "--robots", "--names", "--sensors", "--platforms",
                          "--keyframes", "--keyframe-spacing", "--mode", "--overlap", "--opposite",
                          "--parallel-separation", "--standoff", "--separation", "--drift", "--hres", "--max-range",
                          "--range-noise", "--dropout", "--roughness", "--main-width", "--main-turn", "--no-chamber"})
    EXPECT_NE(help.find(opt), std::string::npos) << opt;
  EXPECT_NE(help.find("os0-128"), std::string::npos);
}

}  // namespace
}  // namespace frame::sim
