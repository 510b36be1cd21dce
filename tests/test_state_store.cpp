// Restart without loss (daemon/state_store): the keyframe snapshot and results.json read
// back exactly; every truncation, bit flip, foreign or corrupt file is moved aside and never
// trusted; a header that announces more than the file holds is rejected before anything is
// allocated; a daemon restarted on its state_dir continues from its keyframes and results,
// publishes them again, and a replay resumes after the restored keyframes.
#include "core/submap/voxel.hpp"
#include "daemon/daemon.hpp"
#include "daemon/message_json.hpp"
#include "daemon/peers.hpp"
#include "daemon/replay.hpp"
#include "daemon/state_store.hpp"
#include "sim/simulate.hpp"
#include "transport/descriptor_wire.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <random>
#include <thread>

#include <csignal>
#include <sys/wait.h>
#include <unistd.h>

using namespace frame;
using namespace frame::daemon;
namespace fs = std::filesystem;
using frame::test::eventually;
using frame::test::read_file;
using frame::test::ring_scan;
using frame::test::ring_sensor;
using frame::test::TempDir;
using frame::test::write_file;

namespace {

Pose random_pose(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Quaterniond q(u(rng), u(rng), u(rng), u(rng));
  q.normalize();
  Pose T = Pose::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = Eigen::Vector3d(50 * u(rng), 50 * u(rng), 5 * u(rng));
  return T;
}

Cloud random_cloud(std::mt19937& rng, size_t n, float extent) {
  std::uniform_real_distribution<float> u(-extent, extent);
  Cloud c;
  for (size_t i = 0; i < n; ++i) c.emplace_back(u(rng), u(rng), 0.2f * u(rng));
  return c;
}

Snapshot make_snapshot(size_t keyframes, size_t q_dim, size_t w_dim, size_t scan_points, uint32_t seed = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  Snapshot s;
  s.robot_id = "robot1";
  s.backend = "fourier";
  s.voxel_m = 0.1;
  VoxelMap map(s.voxel_m);
  for (size_t k = 0; k < keyframes; ++k) {
    KeyframeDescriptor kd;
    kd.keyframe = static_cast<int>(k);
    kd.T_map_sensor = random_pose(rng);
    for (size_t i = 0; i < q_dim; ++i) kd.d.q.push_back(u(rng));
    for (size_t i = 0; i < w_dim; ++i) kd.d.w.push_back(u(rng));
    s.keyframes.push_back(kd);
    map.insert(random_cloud(rng, scan_points, 20.0f), kd.T_map_sensor);
  }
  s.map_points = map.points();
  SensorInfo si;
  si.beams = 16;
  si.vfov_min_deg = -15;
  si.vfov_max_deg = 15;
  si.max_range_m = 100;
  si.estimated = false;
  s.sensor = si;
  return s;
}

bool same_points(Cloud a, Cloud b) {
  const auto less = [](const Eigen::Vector3f& x, const Eigen::Vector3f& y) {
    return std::lexicographical_compare(x.data(), x.data() + 3, y.data(), y.data() + 3);
  };
  std::sort(a.begin(), a.end(), less);
  std::sort(b.begin(), b.end(), less);
  return a == b;
}

void expect_same(const Snapshot& a, const Snapshot& b) {
  EXPECT_EQ(a.robot_id, b.robot_id);
  EXPECT_EQ(a.backend, b.backend);
  EXPECT_EQ(a.voxel_m, b.voxel_m);
  ASSERT_EQ(a.keyframes.size(), b.keyframes.size());
  for (size_t k = 0; k < a.keyframes.size(); ++k) {
    EXPECT_EQ(a.keyframes[k].keyframe, b.keyframes[k].keyframe);
    EXPECT_TRUE(a.keyframes[k].T_map_sensor.matrix() == b.keyframes[k].T_map_sensor.matrix()) << k;
    EXPECT_EQ(a.keyframes[k].d.q, b.keyframes[k].d.q) << k;
    EXPECT_EQ(a.keyframes[k].d.w, b.keyframes[k].d.w) << k;
  }
  EXPECT_TRUE(same_points(a.map_points, b.map_points));
  ASSERT_EQ(a.sensor.has_value(), b.sensor.has_value());
  if (a.sensor) {
    EXPECT_EQ(a.sensor->beams, b.sensor->beams);
    EXPECT_EQ(a.sensor->vfov_min_deg, b.sensor->vfov_min_deg);
    EXPECT_EQ(a.sensor->vfov_max_deg, b.sensor->vfov_max_deg);
    EXPECT_EQ(a.sensor->max_range_m, b.sensor->max_range_m);
    EXPECT_EQ(a.sensor->estimated, b.sensor->estimated);
  }
}

// Header offsets of an encoded snapshot (see the layout in state_store.hpp).
struct HeaderLayout {
  size_t n_keyframes, n_points, q_dim, payload_bytes, header_crc, header_end;
};
HeaderLayout layout_of(const Snapshot& s) {
  HeaderLayout h{};
  size_t o = 8 + 4 + 2 + s.robot_id.size() + 2 + s.backend.size();
  h.q_dim = o;
  o += 4 + 4 + 8;
  h.n_keyframes = o;
  h.n_points = o + 8;
  o += 16 + 1 + 4 + 8 + 8 + 8 + 1;
  h.payload_bytes = o;
  o += 8 + 4;
  h.header_crc = o;
  h.header_end = o + 4;
  return h;
}
template <typename T>
void poke(std::string& bytes, size_t at, T v) {
  std::memcpy(&bytes[at], &v, sizeof v);  // the test machine is little-endian, as the format
}
void reseal_header(std::string& bytes, const HeaderLayout& h) {
  poke<uint32_t>(bytes, h.header_crc, crc32_bytes(bytes.data(), h.header_crc));
}

}  // namespace

// ---- snapshot ------------------------------------------------------------------------

TEST(StateStore, SnapshotRoundTripIsExact) {
  TempDir dir;
  const Snapshot s = make_snapshot(25, 64, 240, 2000);
  ASSERT_GT(s.map_points.size(), 10000u);
  save_snapshot(dir.path, s);
  EXPECT_EQ(dir.files(), std::vector<std::string>{kSnapshotFile}) << "a temporary file was left";
  Snapshot back;
  const LoadReport r = load_snapshot(dir.path, "robot1", "fourier", 0.1, &back);
  ASSERT_EQ(r.status, LoadStatus::loaded) << r.detail;
  EXPECT_EQ(r.problem, LoadProblem::none);
  expect_same(s, back);
}

TEST(StateStore, AbsentSnapshotIsAbsentAndEmptyOneLoads) {
  TempDir dir;
  Snapshot back;
  EXPECT_EQ(load_snapshot(dir.path, "robot1", "fourier", 0.1, &back).status, LoadStatus::absent);
  Snapshot empty;
  empty.robot_id = "robot1";
  empty.backend = "fourier";
  save_snapshot(dir.path, empty);
  const LoadReport r = load_snapshot(dir.path, "robot1", "fourier", 0.1, &back);
  EXPECT_EQ(r.status, LoadStatus::loaded) << r.detail;
  EXPECT_TRUE(back.keyframes.empty());
  EXPECT_FALSE(back.sensor.has_value());
}

// Re-inserting a map's centroids into a VoxelMap of the same voxel size gives the same
// voxels: the restored map answers spheres exactly as the one saved.
TEST(StateStore, CentroidsRebuildTheSameVoxels) {
  std::mt19937 rng(5);
  for (double voxel : {0.1, 0.25, 0.5}) {
    VoxelMap map(voxel);
    for (int k = 0; k < 20; ++k) map.insert(random_cloud(rng, 5000, 30.0f), random_pose(rng));
    VoxelMap rebuilt(voxel);
    rebuilt.insert(map.points());
    EXPECT_EQ(rebuilt.size(), map.size()) << voxel;
    EXPECT_TRUE(same_points(rebuilt.points(), map.points())) << voxel;
    for (int i = 0; i < 5; ++i) {
      const Eigen::Vector3d c = random_pose(rng).translation() * 0.3;
      EXPECT_TRUE(same_points(rebuilt.sphere(c, 8.0), map.sphere(c, 8.0))) << voxel;
    }
  }
}

// Every prefix of a snapshot is rejected and moved aside; nothing of it is returned.
TEST(StateStore, SnapshotTruncatedAtEveryByteIsMovedAside) {
  TempDir dir;
  const Snapshot s = make_snapshot(2, 4, 6, 3);
  const std::string bytes = encode_snapshot(s);
  ASSERT_LT(bytes.size(), 600u);
  const std::string file = dir.path + "/" + kSnapshotFile;
  for (size_t n = 0; n < bytes.size(); ++n) {
    write_file(file, bytes.substr(0, n));
    Snapshot back = make_snapshot(1, 1, 1, 1);  // must be cleared
    const LoadReport r = load_snapshot(dir.path, "robot1", "fourier", 0.1, &back);
    ASSERT_EQ(r.status, LoadStatus::moved_aside) << "prefix of " << n << " bytes trusted";
    EXPECT_NE(r.problem, LoadProblem::none);
    EXPECT_TRUE(back.keyframes.empty() && back.map_points.empty()) << n;
    EXPECT_FALSE(fs::exists(file)) << n;
    ASSERT_FALSE(r.moved_to.empty()) << n;
    EXPECT_EQ(read_file(r.moved_to), bytes.substr(0, n)) << n;
    EXPECT_NE(r.moved_to.find(std::string(kSnapshotFile) + ".corrupt-"), std::string::npos) << r.moved_to;
    fs::remove(r.moved_to);
  }
  write_file(file, bytes);
  Snapshot back;
  EXPECT_EQ(load_snapshot(dir.path, "robot1", "fourier", 0.1, &back).status, LoadStatus::loaded);
}

// Every single-bit flip anywhere in the file is detected (magic, version, header CRC,
// payload CRC) and the file moved aside.
TEST(StateStore, SnapshotBitFlipsAreDetected) {
  TempDir dir;
  const Snapshot s = make_snapshot(2, 4, 6, 3);
  const std::string bytes = encode_snapshot(s);
  const std::string file = dir.path + "/" + kSnapshotFile;
  size_t trusted = 0, tried = 0;
  for (size_t i = 0; i < bytes.size(); ++i)
    for (int bit = 0; bit < 8; ++bit) {
      std::string b = bytes;
      b[i] = static_cast<char>(b[i] ^ (1 << bit));
      write_file(file, b);
      Snapshot back;
      const LoadReport r = load_snapshot(dir.path, "robot1", "fourier", 0.1, &back);
      ++tried;
      if (r.status != LoadStatus::moved_aside || !back.keyframes.empty()) ++trusted;
      if (!r.moved_to.empty()) fs::remove(r.moved_to);
    }
  EXPECT_EQ(trusted, 0u) << "of " << tried << " single-bit flips";
}

TEST(StateStore, SnapshotOfAnotherRobotBackendOrVoxelIsNotTrusted) {
  const Snapshot s = make_snapshot(3, 8, 8, 50);
  struct Case { std::string robot, backend; double voxel; LoadProblem want; };
  for (const Case& c : {Case{"robot2", "fourier", 0.1, LoadProblem::other_robot},
                        Case{"robot1", "learned", 0.1, LoadProblem::other_backend},
                        Case{"robot1", "fourier", 0.2, LoadProblem::other_voxel}}) {
    TempDir dir;
    save_snapshot(dir.path, s);
    Snapshot back;
    const LoadReport r = load_snapshot(dir.path, c.robot, c.backend, c.voxel, &back);
    EXPECT_EQ(r.status, LoadStatus::moved_aside);
    EXPECT_EQ(r.problem, c.want) << to_string(r.problem) << ": " << r.detail;
    EXPECT_TRUE(back.keyframes.empty());
    EXPECT_TRUE(fs::exists(r.moved_to));
  }
}

// A header announcing 2^40 keyframes (or points) over a file of a few hundred bytes is
// rejected from the sizes alone: were it allocated first, the resize would throw
// (std::bad_alloc / length_error) out of load_snapshot.
TEST(StateStore, HugeCountsInTheHeaderAreRejectedBeforeAllocating) {
  const Snapshot s = make_snapshot(2, 4, 6, 3);
  const std::string good = encode_snapshot(s);
  const HeaderLayout h = layout_of(s);
  ASSERT_EQ(good.size() - h.header_end, 2 * (4 + 96 + 4 * 10) + s.map_points.size() * 12);
  struct Case { size_t at; uint64_t value; const char* what; };
  for (const Case& c : {Case{h.n_keyframes, uint64_t(1) << 40, "keyframes"}, Case{h.n_points, uint64_t(1) << 40, "points"},
                        Case{h.n_keyframes, ~uint64_t(0), "keyframes max"},
                        Case{h.payload_bytes, ~uint64_t(0), "payload bytes"}}) {
    TempDir dir;
    std::string b = good;
    poke<uint64_t>(b, c.at, c.value);
    reseal_header(b, h);  // a consistent header: only the sizes lie
    write_file(dir.path + "/" + kSnapshotFile, b);
    Snapshot back;
    LoadReport r;
    ASSERT_NO_THROW(r = load_snapshot(dir.path, "robot1", "fourier", 0.1, &back)) << c.what;
    EXPECT_EQ(r.status, LoadStatus::moved_aside) << c.what;
    EXPECT_EQ(r.problem, LoadProblem::truncated) << c.what << ": " << r.detail;
  }
  // A descriptor dimension beyond any backend's.
  TempDir dir;
  std::string b = good;
  poke<uint32_t>(b, h.q_dim, 0x7FFFFFFFu);
  reseal_header(b, h);
  write_file(dir.path + "/" + kSnapshotFile, b);
  Snapshot back;
  LoadReport r;
  ASSERT_NO_THROW(r = load_snapshot(dir.path, "robot1", "fourier", 0.1, &back));
  EXPECT_EQ(r.problem, LoadProblem::bad_value) << r.detail;
}

// A snapshot whose CRCs are right but whose values are not (written by a broken build, or
// forged): a non-rigid pose, a NaN in q, an index out of place, a point at 1e30.
TEST(StateStore, SealedButInvalidValuesAreRejected) {
  const auto payload_of = [](const Snapshot& s) { return layout_of(s).header_end; };
  const auto reseal = [&](std::string& b, const Snapshot& s) {
    const HeaderLayout h = layout_of(s);
    poke<uint32_t>(b, h.header_crc - 4, crc32_bytes(b.data() + h.header_end, b.size() - h.header_end));
    reseal_header(b, h);
  };
  const Snapshot s = make_snapshot(2, 4, 6, 3);
  const size_t p0 = payload_of(s);
  struct Case { size_t at; std::function<void(std::string&, size_t)> edit; const char* what; };
  const std::vector<Case> cases = {
      {p0 + 4, [](std::string& b, size_t at) { poke<double>(b, at, 2.0); }, "R(0,0) = 2"},
      {p0 + 4 + 96, [](std::string& b, size_t at) { poke<float>(b, at, std::nanf("")); }, "q NaN"},
      {p0, [](std::string& b, size_t at) { poke<int32_t>(b, at, 7); }, "index 7 at 0"},
      {p0 + 4 + 3 * 8, [](std::string& b, size_t at) { poke<double>(b, at, 1e30); }, "t = 1e30"},
      {0, [](std::string& b, size_t) { poke<float>(b, b.size() - 4, 1e30f); }, "point at 1e30"},
  };
  for (const Case& c : cases) {
    TempDir dir;
    std::string b = encode_snapshot(s);
    c.edit(b, c.at);
    reseal(b, s);
    write_file(dir.path + "/" + kSnapshotFile, b);
    Snapshot back;
    const LoadReport r = load_snapshot(dir.path, "robot1", "fourier", 0.1, &back);
    EXPECT_EQ(r.status, LoadStatus::moved_aside) << c.what;
    EXPECT_EQ(r.problem, LoadProblem::bad_value) << c.what << ": " << to_string(r.problem) << " " << r.detail;
    EXPECT_TRUE(back.keyframes.empty()) << c.what;
  }
}

TEST(StateStore, StaleTemporariesAreRemovedAndOthersKept) {
  TempDir dir;
  write_file(dir.path + "/results.json.tmp.12345", "{");
  write_file(dir.path + "/keyframes.bin.tmp.999", "x");
  write_file(dir.path + "/notes.txt", "keep");
  EXPECT_EQ(remove_stale_temporaries(dir.path), 2u);
  EXPECT_EQ(dir.files(), std::vector<std::string>{"notes.txt"});
}

// A writer killed at a random instant leaves the old file or the new one, whole.
TEST(StateStore, KillDuringAtomicWritesLeavesOldOrNewFile) {
  TempDir dir;
  const std::string p = dir.path + "/" + kSnapshotFile;
  const std::string a(1 << 20, 'a'), b(3 << 20, 'b');
  write_file_atomic(p, a);
  std::mt19937 rng(11);
  int saw_a = 0, saw_b = 0;
  for (int i = 0; i < 20; ++i) {
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      for (int k = 0;; ++k) write_file_atomic(p, k % 2 ? a : b);
    }
    std::this_thread::sleep_for(std::chrono::microseconds(std::uniform_int_distribution<int>(2000, 30000)(rng)));
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    const std::string got = read_file(p);
    ASSERT_TRUE(got == a || got == b) << "try " << i << ": " << got.size() << " bytes, neither file";
    (got == a ? saw_a : saw_b)++;
    EXPECT_EQ(remove_stale_temporaries(dir.path) <= 1, true);
  }
  EXPECT_EQ(dir.files(), std::vector<std::string>{kSnapshotFile});
  std::printf("kills: %d left the 1 MiB file, %d the 3 MiB one\n", saw_a, saw_b);
}

// ---- results.json --------------------------------------------------------------------

namespace {

nlohmann::json good_result(const std::string& peer) {
  return {{"robot", "robot1"}, {"peer", peer}, {"status", "merged"},
          {"T_own_peer", {0.0, -1.0, 0.0, 3.5, 1.0, 0.0, 0.0, -2.0, 0.0, 0.0, 1.0, 0.25}},
          {"own_keyframe", 12}, {"peer_keyframe", 40}, {"fitness", 0.9}, {"rmse_m", 0.05},
          {"inlier_ratio", 0.8}, {"min_eigenvalue", 2.5}, {"stamp", 1.7e9}, {"via", ""}};
}

nlohmann::json good_record(const std::string& peer) {
  return {{"peer", peer}, {"status", "merged"}, {"published", true}, {"trigger", "discovery"},
          {"latency_ms", 900.5}, {"merge_ms", 700.25}, {"descriptor_bytes", 123456}, {"submap_bytes", 65432},
          {"own_keyframes", 60}, {"peer_keyframes", 55}, {"own_map_points", 100000}, {"peer_map_points", 90000},
          {"sphere_requests", 4}, {"sphere_answered", 4}, {"reason", ""}};
}

nlohmann::json state_with(const nlohmann::json& results, const nlohmann::json& merges = nlohmann::json::array()) {
  return {{"robot_id", "robot1"}, {"version", "0.1.0"}, {"results", results}, {"peers", nlohmann::json::array()},
          {"merges", merges}};
}

}  // namespace

TEST(StateStore, ResultsReadBackAndBadEntriesDropped) {
  TempDir dir;
  nlohmann::json nan_fit = good_result("robot3");
  nan_fit["fitness"] = nullptr;  // what nlohmann writes for NaN
  nlohmann::json scaled = good_result("robot4");
  scaled["T_own_peer"][0] = 2.0;  // not a rotation
  nlohmann::json far = good_result("robot5");
  far["T_own_peer"][3] = 1e30;
  nlohmann::json unknown = good_result("robot6");
  unknown["status"] = "probably";
  nlohmann::json foreign = good_result("robot7");
  foreign["robot"] = "robot9";  // another robot's result in our file
  nlohmann::json self = good_result("robot1");
  nlohmann::json short_T = good_result("robot8");
  short_T["T_own_peer"] = {1, 0, 0};
  nlohmann::json dup = good_result("robot2");
  dup["rmse_m"] = 0.3;
  nlohmann::json composed = good_result("robot10");
  composed["status"] = "composed";
  composed["via"] = "robot2";
  nlohmann::json bad_record = good_record("robot2");
  bad_record["latency_ms"] = nullptr;
  const nlohmann::json j = state_with(nlohmann::json::array({good_result("robot2"), nan_fit, scaled, far, unknown, foreign,
                                                             self, short_T, dup, composed, "garbage"}),
                                      nlohmann::json::array({good_record("robot2"), bad_record, good_record("robot10")}));
  write_file(dir.path + "/results.json", j.dump(1));
  std::vector<transport::MergeResultMsg> results;
  std::vector<MergeRecord> history;
  const LoadReport r = load_results(dir.path, "robot1", &results, &history);
  ASSERT_EQ(r.status, LoadStatus::loaded) << r.detail;
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(results[0].peer_id, "robot2");
  EXPECT_EQ(results[0].status, "merged");
  EXPECT_EQ(results[0].rmse_m, 0.05);  // the first one, not the duplicate
  EXPECT_EQ(results[0].T_own_peer[3], 3.5);
  EXPECT_EQ(results[0].own_keyframe, 12);
  EXPECT_EQ(results[1].peer_id, "robot10");
  EXPECT_EQ(results[1].via, "robot2");
  EXPECT_EQ(r.dropped.size(), 10u);
  for (const auto& d : r.dropped) SCOPED_TRACE(d);
  const auto has = [&](const std::string& s) {
    return std::any_of(r.dropped.begin(), r.dropped.end(), [&](const std::string& d) { return d.find(s) != std::string::npos; });
  };
  EXPECT_TRUE(has("robot3: fitness is not finite"));
  EXPECT_TRUE(has("robot4: T_own_peer: the pose's 3x3 part is not a rotation"));
  EXPECT_TRUE(has("robot5: T_own_peer: the pose's translation is beyond 1e6 m"));
  EXPECT_TRUE(has("robot6: unknown status"));
  EXPECT_TRUE(has("robot7: a result of robot \"robot9\""));
  EXPECT_TRUE(has("merge record 1: latency_ms is not finite"));
  ASSERT_EQ(history.size(), 2u);
  EXPECT_EQ(history[0].result.peer_id, "robot2");
  EXPECT_EQ(history[0].merge_ms, 700.25);
  EXPECT_EQ(history[0].sphere_requests, 4);
  EXPECT_EQ(history[1].result.peer_id, "robot10");
  EXPECT_TRUE(fs::exists(dir.path + "/results.json")) << "a sound file with bad entries is not moved";
}

// results.json as the daemon writes it: every MergeResult field under its IDL name and
// T_own_peer in the 4x4 transform shape (daemon/message_json.hpp), read back field for field.
// A result in the shape of older files (robot / peer keys, T_own_peer a flat 12-list, as
// good_result() writes it) in the same file still restores.
TEST(StateStore, ResultsInTheMessageShapeReadBackAndOldShapeStillReads) {
  TempDir dir;
  transport::MergeResultMsg m;
  m.robot_id = "robot1";
  m.peer_id = "robot2";
  m.status = "composed";
  m.T_own_peer = {0.0, -1.0, 0.0, 3.5, 1.0, 0.0, 0.0, -2.0, 0.0, 0.0, 1.0, 0.25};
  m.own_keyframe = -1;
  m.peer_keyframe = -1;
  m.fitness = 0.875;
  m.rmse_m = 0.0625;
  m.inlier_ratio = 0.5;
  m.min_eigenvalue = 12.25;
  m.stamp = 1.75e9;
  m.via = "robot4,robot5";
  const nlohmann::json e = message_json(m);
  EXPECT_EQ(e.size(), 12u) << e.dump();
  EXPECT_EQ(e["robot_id"], "robot1");
  EXPECT_EQ(e["peer_id"], "robot2");
  EXPECT_EQ(e["T_own_peer"], transform_json(from_pose12(m.T_own_peer)));
  EXPECT_EQ(e["T_own_peer"][3], nlohmann::json::array({0.0, 0.0, 0.0, 1.0}));
  EXPECT_EQ(e["T_own_peer"][0][3], 3.5);
  nlohmann::json sheared = e;
  sheared["peer_id"] = "robot6";
  sheared["T_own_peer"][0][1] = -1.5;  // not a rotation
  nlohmann::json no_via = e;
  no_via["peer_id"] = "robot7";
  no_via.erase("via");
  write_file(dir.path + "/results.json",
              state_with(nlohmann::json::array({e, good_result("robot3"), sheared, no_via})).dump(1));
  std::vector<transport::MergeResultMsg> results;
  const LoadReport r = load_results(dir.path, "robot1", &results);
  ASSERT_EQ(r.status, LoadStatus::loaded) << r.detail;
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(transport::first_difference(results[0], m), "");
  EXPECT_EQ(results[1].peer_id, "robot3");
  EXPECT_EQ(results[1].T_own_peer[3], 3.5);
  EXPECT_EQ(results[1].T_own_peer[4], 1.0);
  ASSERT_EQ(r.dropped.size(), 2u);
  EXPECT_NE(r.dropped[0].find("robot6: T_own_peer: the pose's 3x3 part is not a rotation"), std::string::npos) << r.dropped[0];
  EXPECT_NE(r.dropped[1].find("robot7: via is missing"), std::string::npos) << r.dropped[1];
}

TEST(StateStore, CorruptOrForeignResultsFileIsMovedAside) {
  struct Case { std::string text; LoadProblem want; };
  const nlohmann::json good = state_with(nlohmann::json::array({good_result("robot2")}));
  nlohmann::json other_robot = good;
  other_robot["robot_id"] = "robot2";  // the state of another robot
  const std::string other = other_robot.dump();
  const std::string full = good.dump(1);
  for (const Case& c : {Case{"", LoadProblem::bad_json}, Case{"{\"robot_id\": \"robot1\", \"res", LoadProblem::bad_json},
                        Case{full.substr(0, full.size() / 2), LoadProblem::bad_json}, Case{"[1, 2]", LoadProblem::bad_json},
                        Case{"{\"robot_id\": \"robot1\"}", LoadProblem::bad_json}, Case{other, LoadProblem::other_robot}}) {
    TempDir dir;
    write_file(dir.path + "/results.json", c.text);
    std::vector<transport::MergeResultMsg> results{transport::MergeResultMsg{}};
    const LoadReport r = load_results(dir.path, "robot1", &results);
    EXPECT_EQ(r.status, LoadStatus::moved_aside) << c.text;
    EXPECT_EQ(r.problem, c.want) << c.text << ": " << r.detail;
    EXPECT_TRUE(results.empty());
    EXPECT_FALSE(fs::exists(dir.path + "/results.json"));
    EXPECT_EQ(read_file(r.moved_to), c.text);
  }
}

// ---- the daemon on its state_dir (in-process transport) ------------------------------

namespace {

int next_domain() {
  static std::atomic<int> d{700};
  return d++;
}

DaemonConfig config_for(const std::string& id, int domain, const std::string& state_dir) {
  DaemonConfig c;
  c.robot_id = id;
  c.state_dir = state_dir;
  c.transport.backend = "inproc";
  c.transport.domain_id = domain;
  c.daemon.status_period_s = 0.1;
  c.daemon.batch_period_s = 0.1;
  c.daemon.batch_size = 5;
  c.daemon.peer_timeout_s = 1.0;
  c.daemon.min_keyframes = 1000;  // no merges here: the state alone is under test
  return c;
}

Pose at(double x) {
  Pose T = Pose::Identity();
  T.translation() = Eigen::Vector3d(x, 0.5 * x, 0);
  return T;
}

// A listener on the bus: what the restarted daemon publishes.
struct Listener {
  std::unique_ptr<transport::Transport> t;
  std::mutex m;
  std::map<int, Pose> keyframes;  // T_map_sensor as received, by keyframe
  std::vector<transport::MergeResultMsg> results;
  explicit Listener(int domain) {
    transport::TransportConfig c;
    c.backend = "inproc";
    c.domain_id = domain;
    t = transport::make_transport(c);
    transport::Handlers h;
    h.on_descriptors = [this](const transport::DescriptorBatch& b, const transport::Origin&) {
      std::lock_guard<std::mutex> l(m);
      for (const auto& k : b.keyframes) keyframes[k.keyframe] = transport::decode_pose(b, k);
    };
    h.on_merge_result = [this](const transport::MergeResultMsg& r, const transport::Origin&) {
      std::lock_guard<std::mutex> l(m);
      results.push_back(r);
    };
    t->start(h);
  }
  ~Listener() { t->stop(); }
  size_t n_keyframes() {
    std::lock_guard<std::mutex> l(m);
    return keyframes.size();
  }
};

}  // namespace

TEST(StateStore, RestartedDaemonContinuesFromItsStateAndPublishesItAgain) {
  TempDir dir;
  const SensorInfo sensor = ring_sensor();
  size_t map_points = 0;
  {
    const int domain = next_domain();
    Daemon d(config_for("robot1", domain, dir.path), transport::make_transport(config_for("robot1", domain, dir.path).transport));
    EXPECT_EQ(d.stats().restored_keyframes, 0u);
    d.start();
    for (int k = 0; k < 12; ++k) d.add_keyframe(ring_scan(0.3 * k), at(k), k, &sensor);
    ASSERT_TRUE(d.wait_ingested(20.0));
    map_points = d.stats().map_points;
    // Saved once the keyframes are in, and not again while nothing changes (results.json
    // is persisted every 2 s).
    ASSERT_TRUE(eventually([&] { return d.stats().snapshots_saved >= 1; }, 5.0));
    ASSERT_TRUE(eventually([&] {
      Snapshot s;
      return load_snapshot(dir.path, "robot1", descriptor_identity("fourier", DescriptorConfig{}), 0.1, &s).status == LoadStatus::loaded && s.keyframes.size() == 12;
    }, 5.0));
    // The file can be visible before the stats of its save are (a first save may also have
    // caught only the first keyframes): wait for the stats of the whole one.
    EXPECT_TRUE(eventually([&] { return d.stats().snapshot_bytes >= map_points * 12; }, 5.0))
        << "the map points are 12 bytes each: " << d.stats().snapshot_bytes << " bytes";
    const uint64_t saved = d.stats().snapshots_saved;
    std::this_thread::sleep_for(std::chrono::milliseconds(4500));
    EXPECT_EQ(d.stats().snapshots_saved, saved) << "the snapshot was rewritten with nothing changed";
    d.stop();
  }
  // A result as a merge would have left it, plus one that is not a rigid pose.
  {
    nlohmann::json j = nlohmann::json::parse(read_file(dir.path + "/results.json"));
    EXPECT_EQ(j["keyframes"], 12);
    nlohmann::json bad = good_result("robot3");
    bad["T_own_peer"][5] = 3.0;
    j["results"] = nlohmann::json::array({good_result("robot2"), bad});
    j["merges"] = nlohmann::json::array({good_record("robot2")});
    write_file(dir.path + "/results.json", j.dump(1));
  }
  write_file(dir.path + "/keyframes.bin.tmp.4242", "half a snapshot");  // a kill mid-write

  const int domain = next_domain();
  Listener listener(domain);
  Daemon d(config_for("robot1", domain, dir.path), transport::make_transport(config_for("robot1", domain, dir.path).transport));
  const DaemonStats st = d.stats();
  EXPECT_EQ(st.restored_keyframes, 12u);
  EXPECT_EQ(st.keyframes, 12u);
  EXPECT_EQ(st.restored_map_points, map_points);
  EXPECT_EQ(st.restored_results, 1u);
  EXPECT_EQ(st.restored_merges, 1u);
  EXPECT_EQ(st.state_files_moved_aside, 0u);
  EXPECT_FALSE(fs::exists(dir.path + "/keyframes.bin.tmp.4242"));
  ASSERT_EQ(d.results().size(), 1u);
  EXPECT_EQ(d.results()[0].peer_id, "robot2");
  EXPECT_EQ(d.merge_log().size(), 1u);
  d.start();
  // The restored descriptors go out again (to peers that restarted too), then new
  // keyframes continue the numbering.
  ASSERT_TRUE(eventually([&] { return listener.n_keyframes() >= 12; }, 10.0)) << listener.n_keyframes();
  for (int k = 12; k < 15; ++k) d.add_keyframe(ring_scan(0.3 * k), at(k), k, &sensor);
  ASSERT_TRUE(d.wait_ingested(20.0));
  ASSERT_TRUE(eventually([&] { return listener.n_keyframes() >= 15; }, 10.0));
  {
    std::lock_guard<std::mutex> l(listener.m);
    EXPECT_EQ(listener.keyframes.size(), 15u);
    // Positions travel as floats from the batch origin: exact to a few micrometres here.
    for (const auto& [k, T] : listener.keyframes) EXPECT_NEAR(T.translation().x(), double(k), 1e-5) << k;
    ASSERT_FALSE(listener.results.empty()) << "the restored result was not published";
    EXPECT_EQ(listener.results[0].peer_id, "robot2");
    EXPECT_EQ(listener.results[0].T_own_peer[3], 3.5);
  }
  EXPECT_EQ(d.stats().keyframes, 15u);
  d.stop();
  nlohmann::json j = nlohmann::json::parse(read_file(dir.path + "/results.json"));
  EXPECT_EQ(j["keyframes"], 15);
  EXPECT_EQ(j["results"].size(), 1u);
  EXPECT_EQ(j["merges"].size(), 1u) << "the merge history survives the restart";
  Snapshot s;
  ASSERT_EQ(load_snapshot(dir.path, "robot1", descriptor_identity("fourier", DescriptorConfig{}), 0.1, &s).status, LoadStatus::loaded);
  EXPECT_EQ(s.keyframes.size(), 15u);
  ASSERT_TRUE(s.sensor.has_value());
  EXPECT_EQ(s.sensor->beams, 5);
}

// A peer that knew the previous instance resets what it holds of the robot when the new
// instance's Status reaches it: the restored descriptors must come after that Status, not
// before (on DDS, reliable transient-local batches can overtake a best-effort heartbeat).
TEST(StateStore, RestoredDescriptorsFollowTheNewInstancesHeartbeat) {
  TempDir dir;
  const SensorInfo sensor = ring_sensor();
  {
    const int domain = next_domain();
    const DaemonConfig c = config_for("robot1", domain, dir.path);
    Daemon d(c, transport::make_transport(c.transport));
    d.start();
    for (int k = 0; k < 10; ++k) d.add_keyframe(ring_scan(0.3 * k), at(k), k, &sensor);
    ASSERT_TRUE(d.wait_ingested(20.0));
    d.stop();
  }
  const int domain = next_domain();
  // A peer on the bus: heartbeats as robot2, and counts robot1's heartbeats until its first
  // descriptor batch.
  transport::TransportConfig tc;
  tc.backend = "inproc";
  tc.domain_id = domain;
  auto peer = transport::make_transport(tc);
  std::mutex m;
  int statuses = 0, statuses_before_batch = -1;
  transport::Handlers h;
  h.on_status = [&](const transport::Status& s, const transport::Origin&) {
    std::lock_guard<std::mutex> l(m);
    if (s.robot_id == "robot1") ++statuses;
  };
  h.on_descriptors = [&](const transport::DescriptorBatch& b, const transport::Origin&) {
    std::lock_guard<std::mutex> l(m);
    if (b.robot_id == "robot1" && statuses_before_batch < 0) statuses_before_batch = statuses;
  };
  peer->start(h);
  std::atomic<bool> beat{true};
  std::thread heart([&] {
    while (beat) {
      transport::Status s;
      s.robot_id = "robot2";
      s.version = FRAME_VERSION;
      s.descriptor_backend = "fourier";
      s.instance = 42;
      peer->publish(s);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
  const DaemonConfig c = config_for("robot1", domain, dir.path);
  Daemon d(c, transport::make_transport(c.transport));
  ASSERT_EQ(d.stats().restored_keyframes, 10u);
  d.start();
  const bool got = eventually([&] {
    std::lock_guard<std::mutex> l(m);
    return statuses_before_batch >= 0;
  }, 5.0);
  beat = false;
  heart.join();
  d.stop();
  peer->stop();
  ASSERT_TRUE(got) << "the restored descriptors were never published";
  // The hold ends two heartbeat periods after a peer was heard: by then at least two
  // heartbeats of the new instance went out.
  EXPECT_GE(statuses_before_batch, 2);
}

// Descriptors computed with other parameters are not comparable with new ones: a restart
// with another descriptor.sectors does not restore them.
TEST(StateStore, DaemonWithOtherDescriptorParametersDoesNotRestore) {
  TempDir dir;
  const SensorInfo sensor = ring_sensor();
  DaemonConfig c = config_for("robot1", next_domain(), dir.path);
  {
    Daemon d(c, transport::make_transport(c.transport));
    d.start();
    for (int k = 0; k < 6; ++k) d.add_keyframe(ring_scan(0.3 * k), at(k), k, &sensor);
    ASSERT_TRUE(d.wait_ingested(20.0));
    d.stop();
  }
  {
    Daemon d(c, transport::make_transport(c.transport));
    EXPECT_EQ(d.stats().restored_keyframes, 6u);
  }
  c.merge.descriptor.sectors = 90;
  Daemon d(c, transport::make_transport(c.transport));
  EXPECT_EQ(d.stats().restored_keyframes, 0u);
  EXPECT_EQ(d.stats().state_files_moved_aside, 1u);
  EXPECT_EQ(descriptor_identity("fourier", c.merge.descriptor), "fourier sectors=90 rows=16 band_deg=10 band_floor_deg=-6 range_m=0.8..60");
}

// A snapshot that cannot be written (here its temporary path is taken by a directory, as a
// full disk would fail it) does not keep results.json from being written.
TEST(StateStore, UnwritableSnapshotStillWritesResults) {
  TempDir dir;
  fs::create_directories(dir.path + "/" + kSnapshotFile + ".tmp." + std::to_string(::getpid()));
  const SensorInfo sensor = ring_sensor();
  const DaemonConfig c = config_for("robot1", next_domain(), dir.path);
  Daemon d(c, transport::make_transport(c.transport));
  d.start();
  for (int k = 0; k < 3; ++k) d.add_keyframe(ring_scan(0.3 * k), at(k), k, &sensor);
  ASSERT_TRUE(d.wait_ingested(20.0));
  d.stop();
  EXPECT_FALSE(fs::exists(dir.path + "/" + kSnapshotFile));
  ASSERT_TRUE(fs::exists(dir.path + "/results.json"));
  EXPECT_EQ(nlohmann::json::parse(read_file(dir.path + "/results.json"))["keyframes"], 3);
}

TEST(StateStore, DaemonMovesACorruptSnapshotAsideAndStartsEmpty) {
  TempDir dir;
  write_file(dir.path + "/keyframes.bin", "FRAMEKF");
  write_file(dir.path + "/results.json", "{\"robot_id\": \"robot1\", \"resu");
  const int domain = next_domain();
  const DaemonConfig c = config_for("robot1", domain, dir.path);
  Daemon d(c, transport::make_transport(c.transport));
  EXPECT_EQ(d.stats().keyframes, 0u);
  EXPECT_EQ(d.stats().state_files_moved_aside, 2u);
  EXPECT_TRUE(d.results().empty());
  int corrupt = 0;
  for (const auto& f : dir.files()) corrupt += f.find(".corrupt-") != std::string::npos;
  EXPECT_EQ(corrupt, 2);
}

// A replay resumes after the restored keyframes: keyframe k of the sequence is own
// keyframe k, each played once over the two runs.
TEST(StateStore, ReplayResumesAfterTheRestoredKeyframes) {
  TempDir dir;
  sim::SimConfig sc;
  sc.robots = 1;
  sc.keyframes = 20;
  sc.seed = 3;
  sim::write_simulation(sim::simulate(sc), dir.path + "/sim");
  const std::string state = dir.path + "/state";
  DaemonConfig c = config_for("robot1", next_domain(), state);
  c.input.source = "replay";
  c.input.sequence = dir.path + "/sim/robot1";
  c.input.rate_hz = 1000;
  c.input.last = 8;
  {
    Daemon d(c, transport::make_transport(c.transport));
    Replay replay(d, c.input);
    EXPECT_EQ(replay.skipped(), 0u);
    d.start();
    replay.start();
    ASSERT_TRUE(eventually([&] { return replay.done(); }, 30.0));
    ASSERT_TRUE(d.wait_ingested(30.0));
    d.stop();
  }
  c.input.last = SIZE_MAX;
  c.transport.domain_id = next_domain();
  Listener listener(c.transport.domain_id);
  std::vector<Pose> poses;
  {
    Daemon d(c, transport::make_transport(c.transport));
    Replay replay(d, c.input);
    EXPECT_EQ(replay.skipped(), 8u);
    d.start();
    replay.start();
    ASSERT_TRUE(eventually([&] { return replay.done(); }, 30.0));
    ASSERT_TRUE(d.wait_ingested(30.0));
    EXPECT_EQ(replay.played(), 12u);
    EXPECT_EQ(d.stats().keyframes, 20u);
    ASSERT_TRUE(eventually([&] { return listener.n_keyframes() >= 20; }, 10.0));
    d.stop();
  }
  // Own keyframe k carries the sequence's pose k (nothing doubled, nothing shifted).
  {
    std::ifstream f(dir.path + "/sim/robot1/poses.txt");
    std::lock_guard<std::mutex> l(listener.m);
    for (int k = 0; k < 20; ++k) {
      transport::Pose12 p{};
      for (double& v : p) f >> v;
      ASSERT_TRUE(listener.keyframes.count(k)) << k;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) EXPECT_NEAR(listener.keyframes[k].matrix()(r, c), p[4 * r + c], 1e-5) << k;
    }
  }
  // More restored than the sequence holds: nothing is played.
  c.input.last = 5;
  Daemon d(c, transport::make_transport(c.transport));
  Replay replay(d, c.input);
  EXPECT_EQ(replay.skipped(), 5u);
  d.start();
  replay.start();
  ASSERT_TRUE(eventually([&] { return replay.done(); }, 10.0));
  EXPECT_EQ(replay.played(), 0u);
  EXPECT_EQ(d.stats().keyframes, 20u);
  d.stop();
}
