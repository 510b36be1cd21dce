// Sequence directories: every bad input is an error that names the file (and the line);
// corrupt scans are rejected, never read as garbage.
#include "core/io/frame_indexed.hpp"
#include "core/io/sequence.hpp"
#include "test_util.hpp"

#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;

namespace frame {
namespace {

class SequenceDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() / ("frame_seq_" + std::to_string(::getpid()) + "_" +
                                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir / "velodyne");
  }
  void TearDown() override { fs::remove_all(dir); }

  void write(const std::string& rel, const std::string& text) { std::ofstream(dir / rel) << text; }
  void write_scan(int k, const std::vector<float>& xyzi) {
    char name[32];
    std::snprintf(name, sizeof name, "velodyne/%06d.bin", k);
    std::ofstream out(dir / name, std::ios::binary);
    out.write(reinterpret_cast<const char*>(xyzi.data()), static_cast<std::streamsize>(xyzi.size() * 4));
  }
  std::string error_of(const std::function<void()>& f) {
    try {
      f();
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir;
};

const char* kIdentity = "1 0 0 0 0 1 0 0 0 0 1 0\n";

TEST_F(SequenceDir, ReadsPosesScansTimesAndSensor) {
  write("poses.txt", std::string(kIdentity) + "1 0 0 2 0 1 0 3 0 0 1 4\n");
  write("times.txt", "0.0\n0.5\n");
  write("sensor.yaml", "beams: 16\nvfov_min_deg: -15\nvfov_max_deg: 15\nmax_range_m: 100\n");
  write_scan(0, {1, 2, 3, 0, 4, 5, 6, 0});
  write_scan(1, {1, 1, 1, 0});
  const Sequence s = open_sequence(dir.string());
  ASSERT_EQ(s.size(), 2u);
  EXPECT_DOUBLE_EQ(s.poses[1].translation().y(), 3.0);
  EXPECT_EQ(s.times.size(), 2u);
  EXPECT_TRUE(s.has_sensor_yaml);
  EXPECT_EQ(s.sensor.beams, 16);
  const Cloud c = load_scan(s, 0);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_FLOAT_EQ(c[1].z(), 6.0f);
}

TEST_F(SequenceDir, CalibConvertsCameraPoses) {
  // Tr swaps axes; a camera-frame pose P becomes Tr^-1 * P * Tr.
  write("calib.txt", "P0: 1 0 0 0 0 1 0 0 0 0 1 0\nTr: 0 -1 0 0 0 0 -1 0 1 0 0 0\n");
  write("poses.txt", "1 0 0 0 0 1 0 0 0 0 1 5\n");  // camera moved 5 m along its z (forward)
  write_scan(0, {1, 0, 0, 0});
  const Sequence s = open_sequence(dir.string());
  EXPECT_NEAR(s.poses[0].translation().x(), 5.0, 1e-9);  // velodyne forward is x
}

TEST_F(SequenceDir, BadPoseLineNamesFileAndLine) {
  write("poses.txt", std::string(kIdentity) + "1 0 0 0 0 1 0 0 0 0 1\n");
  write_scan(0, {1, 0, 0, 0});
  write_scan(1, {1, 0, 0, 0});
  const std::string e = error_of([&] { open_sequence(dir.string()); });
  EXPECT_NE(e.find("poses.txt:2"), std::string::npos) << e;
  EXPECT_NE(e.find("12 numbers"), std::string::npos) << e;
}

TEST_F(SequenceDir, NonNumberAndNonRotationAreErrors) {
  write("poses.txt", "1 0 0 0 0 1 0 x 0 0 1 0\n");
  write_scan(0, {1, 0, 0, 0});
  EXPECT_NE(error_of([&] { open_sequence(dir.string()); }).find("poses.txt:1: not a number"), std::string::npos);
  write("poses.txt", "2 0 0 0 0 1 0 0 0 0 1 0\n");
  EXPECT_NE(error_of([&] { open_sequence(dir.string()); }).find("not a rotation"), std::string::npos);
}

TEST_F(SequenceDir, MissingScanAndMissingPosesAreErrors) {
  EXPECT_NE(error_of([&] { open_sequence(dir.string()); }).find("poses.txt: cannot open"), std::string::npos);
  write("poses.txt", std::string(kIdentity) + kIdentity);
  write_scan(0, {1, 0, 0, 0});
  const std::string e = error_of([&] { open_sequence(dir.string()); });
  EXPECT_NE(e.find("000001.bin: missing"), std::string::npos) << e;
  EXPECT_NE(error_of([&] { open_sequence((dir / "nope").string()); }).find("not a directory"), std::string::npos);
}

TEST_F(SequenceDir, TimesCountMustMatch) {
  write("poses.txt", kIdentity);
  write("times.txt", "0\n1\n");
  write_scan(0, {1, 0, 0, 0});
  EXPECT_NE(error_of([&] { open_sequence(dir.string()); }).find("2 times for 1 poses"), std::string::npos);
}

TEST_F(SequenceDir, UnknownSensorKeyIsAnError) {
  write("poses.txt", kIdentity);
  write("sensor.yaml", "beams: 16\nvfov: 30\n");
  write_scan(0, {1, 0, 0, 0});
  const std::string e = error_of([&] { open_sequence(dir.string()); });
  EXPECT_NE(e.find("sensor.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("vfov"), std::string::npos) << e;
}

TEST_F(SequenceDir, TruncatedAndCorruptScansAreRejected) {
  write("poses.txt", std::string(kIdentity) + kIdentity);
  write_scan(0, {1, 2, 3, 0, 4, 5});  // 24 bytes: one and a half points
  std::vector<float> garbage(400);
  for (size_t i = 0; i < garbage.size(); ++i) garbage[i] = (i % 4 == 3) ? 0.0f : 3.0e8f;
  write_scan(1, garbage);
  const Sequence s = open_sequence(dir.string());
  EXPECT_NE(error_of([&] { load_scan(s, 0); }).find("truncated"), std::string::npos);
  EXPECT_NE(error_of([&] { load_scan(s, 1); }).find("corrupt"), std::string::npos);
}

TEST_F(SequenceDir, NonFinitePointsAreDropped) {
  write("poses.txt", kIdentity);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  write_scan(0, {1, 2, 3, 0, nan, 0, 0, 0});
  EXPECT_EQ(load_scan(open_sequence(dir.string()), 0).size(), 1u);
}

TEST_F(SequenceDir, FrameIndexedPosesAndPairs) {
  write("poses.txt", std::string("# frame T\n\n7 ") + kIdentity + "12 1 0 0 2 0 1 0 3 0 0 1 4\n");
  const auto poses = read_indexed_poses((dir / "poses.txt").string());
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_EQ(poses[0].frame, 7);
  EXPECT_EQ(poses[1].frame, 12);
  EXPECT_DOUBLE_EQ(poses[1].T.translation().y(), 3.0);
  write("pairs.txt", std::string("7 12 ") + kIdentity + "7 x " + kIdentity);
  try {
    read_scan_pairs((dir / "pairs.txt").string());
    FAIL() << "a pair line without its second frame number was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("pairs.txt:2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_scan_pairs((dir / "absent.txt").string()), InputError);
  write_scan(3, {1, 2, 3, 0});
  EXPECT_EQ(fs::path(indexed_scan_path((dir / "velodyne").string(), 3)).filename(), "000003.bin");
}

TEST(PoseLine, RoundTrips) {
  Pose T = Pose::Identity();
  T.linear() = Rz(0.3);
  T.translation() = Eigen::Vector3d(1.5, -2.25, 3.125);
  const auto back = parse_pose_line(format_pose_line(T));
  ASSERT_TRUE(back.has_value());
  EXPECT_LT((back->matrix() - T.matrix()).norm(), 1e-7);
  EXPECT_FALSE(parse_pose_line("1 2 3").has_value());
}

TEST(AtomicWrite, ReplacesWholeFile) {
  const std::string p = (fs::temp_directory_path() / ("frame_atomic_" + std::to_string(::getpid()))).string();
  write_file_atomic(p, "first");
  write_file_atomic(p, "second");
  std::ifstream in(p);
  std::string s;
  in >> s;
  EXPECT_EQ(s, "second");
  for (const auto& e : fs::directory_iterator(fs::temp_directory_path()))
    EXPECT_EQ(e.path().string().find(p + ".tmp"), std::string::npos) << "temp file left behind";
  fs::remove(p);
}

}  // namespace
}  // namespace frame
