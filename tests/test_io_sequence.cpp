// Sequence directories: every bad input is an error that names the file (and the line);
// corrupt scans are rejected, never read as garbage.
#include "core/io/frame_indexed.hpp"
#include "core/io/pcd_writer.hpp"
#include "core/io/pcl_cloud_io.hpp"
#include "core/io/point_file.hpp"
#include "core/io/sequence.hpp"
#include "core/io/text_readers.hpp"
#include "core/pipeline/offline.hpp"
#include "test_util.hpp"

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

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

// Loading in parallel (read, describe and prepare a scan on any thread, insert in order)
// builds exactly the map and keyframes of the serial path, skips a bad scan with its error,
// with the sensor known (one pass) or estimated from the first scans (two passes).
TEST_F(SequenceDir, ParallelBuildEqualsSerialBuild) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-20.0f, 20.0f);
  std::string poses;
  constexpr int kScans = 40;  // several loader blocks
  for (int k = 0; k < kScans; ++k) {
    poses += "1 0 0 " + std::to_string(0.5 * k) + " 0 1 0 " + std::to_string(0.1 * k) + " 0 0 1 0\n";
    std::vector<float> xyzi;
    for (int i = 0; i < 3000; ++i) xyzi.insert(xyzi.end(), {u(rng), u(rng), 0.1f * u(rng), 0.0f});
    write_scan(k, xyzi);
  }
  write("poses.txt", poses);
  write_scan(17, {1, 2, 3, 0, 4, 5});  // truncated: skipped with a warning
  const auto backend = make_descriptor_backend({});
  for (const bool sensor_yaml : {false, true}) {
    if (sensor_yaml) write("sensor.yaml", "beams: 16\nvfov_min_deg: -15\nvfov_max_deg: 15\nmax_range_m: 100\n");
    const Sequence seq = open_sequence(dir.string());
    BuildOptions serial, parallel;
    serial.threads = 1, parallel.threads = 2;
    BuildStats s1, s2;
    const RobotMap a = build_robot_map(seq, *backend, serial, &s1);
    const RobotMap b = build_robot_map(seq, *backend, parallel, &s2);
    EXPECT_EQ(s1.skipped_scans, 1u);
    EXPECT_EQ(s2.skipped_scans, 1u);
    ASSERT_EQ(a.keyframes.size(), static_cast<size_t>(kScans - 1));
    ASSERT_EQ(a.keyframes.size(), b.keyframes.size());
    for (size_t i = 0; i < a.keyframes.size(); ++i) {
      EXPECT_EQ(a.keyframes[i].keyframe, b.keyframes[i].keyframe);
      EXPECT_TRUE(a.keyframes[i].T_map_sensor.isApprox(b.keyframes[i].T_map_sensor, 0.0));
      EXPECT_EQ(a.keyframes[i].d.q, b.keyframes[i].d.q) << i;
      EXPECT_EQ(a.keyframes[i].d.w, b.keyframes[i].d.w) << i;
    }
    EXPECT_EQ(a.keyframes[17].keyframe, 18);
    const Cloud pa = a.map.points(), pb = b.map.points();
    ASSERT_EQ(pa.size(), pb.size());
    ASSERT_GT(pa.size(), 50000u);
    for (size_t i = 0; i < pa.size(); ++i) ASSERT_EQ(pa[i], pb[i]) << i;  // bit for bit
    // And the map of plain inserts, scan by scan, into an index grown from empty (the loader
    // sizes its index from the first block).
    VoxelMap plain(serial.map_voxel_m);
    for (size_t k = 0; k < seq.size(); ++k)
      if (k != 17) plain.insert(load_scan(seq, k), seq.poses[k]);
    EXPECT_EQ(plain.points(), pa);
    EXPECT_GT(s2.load_ms + s2.descriptors_ms, 0.0);
  }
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


// ---------------------------------------------------------------- files, exit codes, fuzzing

std::string temp_file(const std::string& name, const std::string& bytes) {
  const fs::path p = fs::temp_directory_path() / ("frame_io_" + std::to_string(::getpid()) + "_" + name);
  std::ofstream(p, std::ios::binary) << bytes;
  return p.string();
}

// What load_cloud(path) does in a child process whose address space is capped at 512 MiB
// more than it has now: "ok", "error: <InputError message>", "other: <exception>" or
// "signal N". The cap makes an allocation sized by a lying header fail (std::bad_alloc),
// where an unbounded machine would swap or be OOM-killed.
std::string load_in_capped_child(const std::string& path, double* seconds) {
  int fds[2];
  if (::pipe(fds) != 0) return "pipe failed";
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    std::ifstream statm("/proc/self/statm");
    size_t pages = 0;
    statm >> pages;
    const rlim_t cap = static_cast<rlim_t>(pages) * static_cast<rlim_t>(::sysconf(_SC_PAGESIZE)) + (rlim_t{512} << 20);
    const rlimit lim{cap, cap};
    ::setrlimit(RLIMIT_AS, &lim);
    std::string out;
    try {
      load_cloud(path);
      out = "ok";
    } catch (const InputError& e) {
      out = std::string("error: ") + e.what();
    } catch (const std::exception& e) {
      out = std::string("other: ") + e.what();
    }
    (void)!::write(fds[1], out.data(), out.size());
    ::_exit(0);
  }
  ::close(fds[1]);
  std::string got;
  char buf[512];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) got.append(buf, static_cast<size_t>(n));
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (WIFSIGNALED(status)) return "signal " + std::to_string(WTERMSIG(status));
  return got;
}

std::string pcd_header(const std::string& data, const std::string& points, const std::string& fields = "x y z") {
  return "# .PCD v0.7\nVERSION 0.7\nFIELDS " + fields + "\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH " + points +
         "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + points + "\nDATA " + data + "\n";
}

std::string garbage(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::string s(n, '\0');
  for (auto& c : s) c = static_cast<char>(rng());
  return s;
}

// The crash: a header claiming POINTS 2000000000 in a 1 kB file. Every encoding,
// PCD and PLY, fails at once with an error naming the file and what is wrong, in bounded
// memory, instead of a segfault inside a reader or 23.7 GB before the OOM killer.
TEST(PointFile, LyingHeaderFailsFastInBoundedMemory) {
  struct Case { std::string name, bytes, expect; };
  // binary_compressed: a 900-byte payload that says it holds what the header claims.
  std::string compressed = pcd_header("binary_compressed", "200000000");
  const uint32_t packed = 900, unpacked = 200000000u * 12u;
  compressed += std::string(reinterpret_cast<const char*>(&packed), 4) + std::string(reinterpret_cast<const char*>(&unpacked), 4);
  compressed += garbage(900, 3);
  const std::vector<Case> cases = {
      {"binary.pcd", pcd_header("binary", "2000000000"), "truncated"},
      {"ascii.pcd", pcd_header("ascii", "2000000000") + "1 2 3\n", "truncated"},
      {"compressed.pcd", compressed, "corrupt"},
      {"points_only.pcd", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 2000000000\nDATA binary\n", "POINTS = 2000000000"},
      {"width_height.pcd", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4294967295\nHEIGHT 4294967295\nDATA binary\n", "POINTS"},
      {"huge_count.pcd", "FIELDS x y z w\nSIZE 4 4 4 8\nTYPE F F F F\nCOUNT 1 1 1 4000000000\nWIDTH 1\nDATA binary\n", "COUNT"},
      {"vertex.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\nproperty float x\nproperty float y\n"
                     "property float z\nend_header\n", "truncated"},
      {"vertex_big.ply", "ply\nformat binary_big_endian 1.0\nelement face 2000000000\nproperty list uchar int idx\n"
                         "element vertex 2000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n", "truncated"},
      {"vertex_ascii.ply", "ply\nformat ascii 1.0\nelement vertex 2000000000\nproperty float x\nproperty float y\n"
                           "property float z\nend_header\n1 2 3\n", "truncated"},
  };
  for (const auto& c : cases) {
    // 1 kB files: binary ones padded with random bytes, text ones with blank lines.
    std::string bytes = c.bytes;
    const size_t pad = 1024 - std::min<size_t>(1024, bytes.size());
    bytes += c.name.find("ascii") != std::string::npos ? std::string(pad, '\n') : garbage(pad, 7);
    const std::string path = temp_file(c.name, bytes);
    double seconds = 0;
    const std::string got = load_in_capped_child(path, &seconds);
    EXPECT_EQ(got.rfind("error: " + path + ": ", 0), 0u) << c.name << ": " << got;
    EXPECT_NE(got.find(c.expect), std::string::npos) << c.name << ": " << got;
    EXPECT_LT(seconds, 1.0) << c.name << " took " << seconds << " s";
    fs::remove(path);
  }
}

// Random bytes where a header should be: an error, never a crash or a hang.
TEST(PointFile, GarbageHeadersAreErrors) {
  for (unsigned seed = 0; seed < 20; ++seed)
    for (const char* ext : {".pcd", ".ply"}) {
      const std::string prefix = std::string(ext) == ".pcd" ? (seed % 2 ? "FIELDS x y z\n" : "") : "ply\n";
      const std::string path = temp_file("garbage" + std::to_string(seed) + ext, prefix + garbage(1024, seed));
      double seconds = 0;
      const std::string got = load_in_capped_child(path, &seconds);
      EXPECT_EQ(got.rfind("error: " + path, 0), 0u) << got;
      EXPECT_LT(seconds, 1.0);
      fs::remove(path);
    }
}

// Scans are read into one buffer a thread: a short file after a long one is exactly its own
// bytes (the view ends at the file's size, not the buffer's), and so is its cloud.
TEST(PointFile, ReusedBufferHoldsOnlyTheFileRead) {
  const auto bin = [](size_t points, float base) {
    std::string b;
    for (size_t i = 0; i < points; ++i) {
      const float v[4] = {base + static_cast<float>(i), 1.0f, 2.0f, 0.5f};
      b.append(reinterpret_cast<const char*>(v), sizeof v);
    }
    return b;
  };
  const std::string large = temp_file("reuse_large.bin", bin(1000, 100.0f));
  const std::string small = temp_file("reuse_small.bin", bin(3, -5.0f));
  std::vector<char> buffer;
  EXPECT_EQ(read_file_bounded(large, 1 << 20, buffer).size(), 16000u);
  const std::string_view view = read_file_bounded(small, 1 << 20, buffer);
  EXPECT_EQ(view.size(), 48u);
  EXPECT_GE(buffer.size(), 16000u);  // kept for the next file
  EXPECT_EQ(std::string(view), bin(3, -5.0f));
  EXPECT_EQ(load_cloud(large).size(), 1000u);
  const Cloud c = load_cloud(small);  // the same thread's buffer, after the long file
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[2].x(), -3.0f);
  fs::remove(large);
  fs::remove(small);
}

TEST(PointFile, PcdWithoutXyzNamesTheFile) {
  const std::string path = temp_file("noxyz.pcd", pcd_header("ascii", "1", "a b c") + "1 2 3\n");
  try {
    load_cloud(path);
    FAIL() << "a PCD without x y z was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": no x, y and z"), std::string::npos) << e.what();
  }
  fs::remove(path);
}

TEST(PointFile, HeaderInconsistenciesAreNamed) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n", "as many entries"},
      {"FIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nWIDTH 1\nDATA ascii\n", "SIZE must be 1, 2, 4 or 8"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nWIDTH 1\nDATA ascii\n", "TYPE must be F, I or U"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F U\nWIDTH 1\nDATA ascii\n", "field z must be one float"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 3\nDATA ascii\n", "WIDTH x HEIGHT = 4 but POINTS = 3"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH -1\nDATA ascii\n", "WIDTH must be one whole number"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA lzma\n", "DATA must be"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\n", "no DATA line"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nDATA ascii\n1 2 3\n1 2\n", ":7: expected 3 values, got 2"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 q\n", ":6: not a number"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n1 2 3\n4 5 6\n", "more points than"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA binary\n12345678901", "truncated"},
      {"hello world\n", ":1: not a PCD header line"},
  };
  for (const auto& [text, expect] : cases) {
    try {
      parse_pcd(text, "t.pcd");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what() << " (expected " << expect << ")";
      EXPECT_EQ(std::string(e.what()).rfind("t.pcd", 0), 0u) << e.what();
    }
  }
}

TEST(PointFile, TruncatedPlyIsAnError) {
  std::string ply = "ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\n"
                    "property float z\nend_header\n";
  ply += std::string(50 * 12, '\0');
  const std::string path = temp_file("trunc.ply", ply);
  try {
    load_cloud(path);
    FAIL() << "a truncated PLY was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(path + ": truncated"), std::string::npos) << e.what();
  }
  fs::remove(path);
  for (const auto& [text, expect] : std::vector<std::pair<std::string, std::string>>{
           {"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 5\n", "truncated"},
           {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n", "no x, y and z"},
           {"ply\nformat ascii 2.0\n", ":2: expected \"format"},
           {"ply\nformat ascii 1.0\nproperty float x\n", ":3: a property before any element"},
           {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n", "no end_header"},
           {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 zz\n", ":8: not a number"},
           {"PLY\n", "not a PLY file"}}) {
    try {
      parse_ply(text, "t.ply");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what() << " (expected " << expect << ")";
    }
  }
}

// The reader against what PCL writes, in each of PCL's encodings.
TEST(PointFile, ReadsEveryPclEncoding) {
  Cloud c;
  for (int i = 0; i < 2000; ++i) c.emplace_back(0.01f * i, -0.5f * (i % 7), 3.0f + (i % 3));  // repetitive: LZF back-references
  for (auto [enc, name] : {std::pair{PclEncoding::PcdAscii, "a.pcd"}, std::pair{PclEncoding::PcdBinary, "b.pcd"},
                           std::pair{PclEncoding::PcdBinaryCompressed, "c.pcd"}, std::pair{PclEncoding::PlyAscii, "a.ply"},
                           std::pair{PclEncoding::PlyBinary, "b.ply"}}) {
    const std::string path = (fs::temp_directory_path() / ("frame_io_" + std::to_string(::getpid()) + name)).string();
    write_pcl_cloud(path, c, enc);
    const Cloud back = load_cloud(path);
    ASSERT_EQ(back.size(), c.size()) << name;
    float err = 0;
    for (size_t i = 0; i < c.size(); ++i) err = std::max(err, (back[i] - c[i]).cwiseAbs().maxCoeff());
    EXPECT_LT(err, 1e-4f) << name;
    fs::remove(path);
  }
}

// save_pcd_atomic's file is byte for byte PCL's binary PCD of the same cloud (frame writes it
// without PCL), non-finite points included, and an empty cloud is a header alone.
TEST(PointFile, PcdWriterWritesPclsBinaryFile) {
  Cloud some;
  for (int i = 0; i < 1500; ++i) some.emplace_back(0.37f * i - 200.0f, -1e-3f * i, 1e3f + i);
  some[7] = Eigen::Vector3f(std::nanf(""), 1.0f, 2.0f);
  some[11] = Eigen::Vector3f(1.0f, INFINITY, -INFINITY);
  const std::string dir = (fs::temp_directory_path() / ("frame_pcdw_" + std::to_string(::getpid()))).string();
  fs::create_directories(dir);
  for (const Cloud& c : {some, Cloud{Eigen::Vector3f(1, 2, 3)}, Cloud{}}) {
    write_pcl_cloud(dir + "/pcl.pcd", c, PclEncoding::PcdBinary);
    save_pcd_atomic(dir + "/frame.pcd", c);
    const std::string pcl = read_file_bounded(dir + "/pcl.pcd", kMaxCloudFileBytes);
    EXPECT_EQ(read_file_bounded(dir + "/frame.pcd", kMaxCloudFileBytes), pcl) << c.size() << " points";
    EXPECT_EQ(encode_pcd_binary(c), pcl) << c.size() << " points";
    if (c.size() == 1) {
      EXPECT_EQ(load_cloud(dir + "/frame.pcd"), c);
    }
  }
  fs::remove_all(dir);
}

// Big-endian PLY with a face element (lists) before the vertices, and double coordinates.
TEST(PointFile, PlyBigEndianWithListsBeforeVertices) {
  std::string ply = "ply\nformat binary_big_endian 1.0\ncomment x\nelement face 2\nproperty list uchar int idx\n"
                    "element vertex 2\nproperty double x\nproperty double y\nproperty double z\nproperty uchar r\nend_header\n";
  auto be = [](const void* p, size_t n) { std::string s(static_cast<const char*>(p), n); std::reverse(s.begin(), s.end()); return s; };
  for (int f = 0; f < 2; ++f) {
    ply += char(2);
    for (int k = 0; k < 2; ++k) { const int32_t v = k; ply += be(&v, 4); }
  }
  for (double v : {1.5, -2.0, 3.25, 4.0, 5.0, 6.0}) {
    ply += be(&v, 8);
    if (v == 3.25 || v == 6.0) ply += char(7);
  }
  const Cloud c = parse_ply(ply, "t.ply");
  ASSERT_EQ(c.size(), 2u);
  EXPECT_FLOAT_EQ(c[0].x(), 1.5f);
  EXPECT_FLOAT_EQ(c[0].z(), 3.25f);
  EXPECT_FLOAT_EQ(c[1].y(), 5.0f);
}

// All-NaN, all-Inf and empty scans are no scan: load_scan rejects them (callers skip them,
// and `frame merge` turns a sequence of them into bad input).
TEST_F(SequenceDir, ScansWithNoFinitePointAreRejected) {
  write("poses.txt", std::string(kIdentity) + kIdentity + kIdentity);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  write_scan(0, {nan, nan, nan, 0, nan, 1, 2, 0});
  write_scan(1, {inf, 1, 1, 0, -inf, 2, 2, 0});
  write_scan(2, {});
  const Sequence s = open_sequence(dir.string());
  for (size_t k = 0; k < 3; ++k) EXPECT_NE(error_of([&] { load_scan(s, k); }).find("no usable point"), std::string::npos) << k;
  EXPECT_TRUE(load_cloud(s.scans[2]).empty());  // the file itself is well formed
}

TEST_F(SequenceDir, HugeTranslationPoseIsRejected) {
  write("poses.txt", std::string(kIdentity) + "1 0 0 1e30 0 1 0 0 0 0 1 0\n");
  write_scan(0, {1, 0, 0, 0});
  write_scan(1, {1, 0, 0, 0});
  const std::string e = error_of([&] { open_sequence(dir.string()); });
  EXPECT_NE(e.find("poses.txt:2: "), std::string::npos) << e;
  EXPECT_NE(e.find("translation"), std::string::npos) << e;
  EXPECT_FALSE(parse_pose_line("1 0 0 1e30 0 1 0 0 0 0 1 0").has_value());
}

TEST_F(SequenceDir, SensorCalibAndTimesValuesAreChecked) {
  write("poses.txt", kIdentity);
  write_scan(0, {1, 0, 0, 0});
  for (const auto& [yaml, expect] : std::vector<std::pair<std::string, std::string>>{
           {"max_range_m: .nan\n", "sensor.yaml:1: max_range_m must be a finite number"},
           {"max_range_m: .inf\n", "max_range_m must be a finite"},
           {"beams: 100000\n", "beams must be 0"},
           {"vfov_min_deg: -200\n", "vfov_min_deg must be"},
           {"beams: [[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]\n", "nested deeper"},
           {"range_noise_m: -1\n", "range_noise_m must be"}}) {
    write("sensor.yaml", yaml);
    EXPECT_NE(error_of([&] { open_sequence(dir.string()); }).find(expect), std::string::npos) << yaml;
  }
  fs::remove(dir / "sensor.yaml");
  write("calib.txt", "Tr: 1 0 0 1e30 0 1 0 0 0 0 1 0\n");
  EXPECT_NE(error_of([&] { open_sequence(dir.string()); }).find("calib.txt:1: Tr:"), std::string::npos);
  write("calib.txt", "Tr: 1 0 0 500 0 1 0 0 0 0 1 0\n");
  EXPECT_NE(error_of([&] { open_sequence(dir.string()); }).find("sensor-to-sensor"), std::string::npos);
  write("calib.txt", "Tr: 1 0 0 nan 0 1 0 0 0 0 1 0\n");
  EXPECT_NE(error_of([&] { open_sequence(dir.string()); }).find("Tr: needs 12 numbers"), std::string::npos);
  fs::remove(dir / "calib.txt");
  write("poses.txt", std::string(kIdentity) + kIdentity);
  write_scan(1, {1, 0, 0, 0});
  write("times.txt", "1.0\n0.5\n");
  EXPECT_NE(error_of([&] { open_sequence(dir.string()); }).find("times.txt:2: times go backwards"), std::string::npos);
}

// The fuzzers' seed corpus (tests/fuzz/make_corpus.py) holds every PCD/PLY variant the
// readers accept; each must read as points, or the fuzzers start from rejected inputs.
TEST(PointFile, FuzzSeedCorpusReads) {
  size_t n = 0;
  for (const char* target : {"fuzz_pcd", "fuzz_ply", "fuzz_scan_bin"}) {
    const fs::path d = fs::path(FRAME_SOURCE_DIR) / "tests/fuzz/corpus" / target;
    for (const auto& e : fs::directory_iterator(d)) {
      const std::string bytes = read_file_bounded(e.path().string(), 1 << 20);
      const std::string t = target;
      const Cloud c = t == "fuzz_pcd" ? parse_pcd(bytes, e.path().string())
                      : t == "fuzz_ply" ? parse_ply(bytes, e.path().string())
                                        : parse_kitti_bin(bytes, e.path().string());
      EXPECT_FALSE(c.empty()) << e.path();
      ++n;
    }
  }
  EXPECT_GE(n, 14u);
}

// A real PCD (../shared/data/hdl32_pair, written by PCL: x y z intensity, binary).
TEST(PointFile, ReadsRealHdl32Pcd) {
  FRAME_REQUIRE_DATA("hdl32_pair/source.pcd");
  const Cloud c = load_cloud(test::data_path("hdl32_pair/source.pcd"));
  EXPECT_GT(c.size(), 60000u);
  EXPECT_LE(c.size(), 69792u);  // the header's POINTS, less the NaN returns
  Eigen::Vector3f lo = c[0], hi = c[0];
  for (const auto& p : c) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  EXPECT_GT((hi - lo).maxCoeff(), 20.0f);   // a LiDAR scan spans tens of metres
  EXPECT_LT((hi - lo).maxCoeff(), 500.0f);
}

}  // namespace
}  // namespace frame
