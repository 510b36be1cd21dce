// The multi-process swarm test: real `framed` processes on loopback DDS (two on Fast DDS,
// one on Cyclone DDS: the vendors interoperate over RTPS), each replaying one simulated
// robot's sequence (different LiDARs). Every daemon must publish a T12 for every peer
// within the time budget, each within 0.10 m and 0.5 deg of the ground truth. Also: the
// real BALM split (when ../shared/data is present), and a robot that joins late.
// Reports bytes per merge (descriptor sets + spheres) and each daemon's CPU and memory.
//
// THE NETWORK RULE: every participant here is bound to loopback (interfaces: [lo]) and the
// domain id is derived from the pid, so that parallel runs do not meet.
#include "config/config.hpp"
#include "core/io/sequence.hpp"
#include "sim/simulate.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <optional>
#include <sstream>
#include <thread>

extern char** environ;

namespace fs = std::filesystem;
using frame::Pose;
using json = nlohmann::json;

namespace {

// The requirement for simulated robots (exact ground truth).
struct Tolerance {
  double t_m = 0.10, r_deg = 0.5;
};
// BALM's reference is odometry quality (scans taken standing still agree to ~2 cm, the
// world frame is level to ~3 deg): the tolerance of tests/test_merge_balm.cpp.
const Tolerance kBalm{0.20, 1.0};

std::string framed_path() { return std::string(FRAME_BINARY_DIR) + "/daemon/framed"; }

// A domain id for this process and case: 0..232, away from the default 0.
int test_domain(int case_index) { return 100 + static_cast<int>((::getpid() * 7 + case_index * 31) % 120); }

double steady() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

struct RobotSpec {
  std::string id;
  std::string backend;   // fastdds | cyclonedds
  std::string sequence;
  size_t first = 0, last = SIZE_MAX;
};

class Framed {
 public:
  Framed(const RobotSpec& r, int domain, const fs::path& dir, double rate_hz, int min_keyframes) : id_(r.id) {
    state_ = dir / ("state_" + r.id);
    log_ = dir / ("framed_" + r.id + ".log");
    const fs::path cfg = dir / (r.id + ".yaml");
    std::ofstream(cfg) << "robot_id: " << r.id << "\nstate_dir: " << state_.string() << "\nlog_level: info\n"
                       << "network: {backend: " << r.backend << ", domain_id: " << domain << ", interfaces: [lo]}\n"
                       << "input: {source: replay, sequence: " << r.sequence << ", rate_hz: " << rate_hz
                       << ", first: " << r.first << ", last: " << (r.last == SIZE_MAX ? std::string("end") : std::to_string(r.last))
                       << "}\n"
                       << "daemon: {status_period_s: 0.5, batch_period_s: 0.5, min_keyframes: " << min_keyframes
                       << ", remerge_growth: 0.5, peer_timeout_s: 10, submap_timeout_s: 3}\n";
    frame::load_config(cfg.string());  // fail here, not in the daemon, on a bad config
    std::vector<std::string> args{framed_path(), "--config", cfg.string()};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    const int rc = posix_spawn(&pid_, argv[0], &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw std::runtime_error("cannot start " + framed_path());
  }
  ~Framed() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  const std::string& id() const { return id_; }
  pid_t pid() const { return pid_; }
  std::string log() const {
    std::ifstream in(log_);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

  json state() const {
    std::ifstream in(state_ / "results.json");
    if (!in) return json();
    try {
      return json::parse(in);
    } catch (...) {
      return json();  // atomic writes: a parse error is not expected, but retry anyway
    }
  }

  // CPU seconds (user + system) and peak resident memory (MiB) from /proc.
  std::pair<double, double> cpu_and_peak_mib() const {
    std::ifstream st("/proc/" + std::to_string(pid_) + "/stat");
    std::string s((std::istreambuf_iterator<char>(st)), {});
    double cpu = 0;
    const auto close = s.rfind(')');
    if (close != std::string::npos) {
      std::istringstream rest(s.substr(close + 2));
      std::string f;
      long long utime = 0, stime = 0;
      for (int i = 3; i <= 15 && rest >> f; ++i) {
        if (i == 14) utime = std::stoll(f);
        if (i == 15) stime = std::stoll(f);
      }
      cpu = static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
    }
    std::ifstream status("/proc/" + std::to_string(pid_) + "/status");
    std::string line;
    double hwm = 0;
    while (std::getline(status, line))
      if (line.rfind("VmHWM:", 0) == 0) hwm = std::stod(line.substr(6)) / 1024.0;
    return {cpu, hwm};
  }

  // SIGTERM; returns the seconds it took to exit and its exit status (-1 when it had to be killed).
  std::pair<double, int> terminate() {
    const double t0 = steady();
    ::kill(pid_, SIGTERM);
    int status = 0;
    while (steady() - t0 < 5.0) {
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return {steady() - t0, WIFEXITED(status) ? WEXITSTATUS(status) : -1};
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return {steady() - t0, -1};
  }

 private:
  std::string id_;
  fs::path state_, log_;
  pid_t pid_ = -1;
};

Pose pose_of(const json& T12) {
  Pose T = Pose::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = T12.at(r * 4 + c).get<double>();
    T.translation()(r) = T12.at(r * 4 + 3).get<double>();
  }
  return T;
}

// Result of `robot` about `peer` when it is merged or composed.
std::optional<json> result_of(const json& state, const std::string& peer) {
  if (!state.is_object()) return std::nullopt;
  for (const auto& r : state["results"])
    if (r["peer"] == peer && (r["status"] == "merged" || r["status"] == "composed")) return r;
  return std::nullopt;
}

// Waits until every daemon has a result within tolerance for every peer (a result that
// is off is reported at the end, not waited out: it may still be replaced by a better one).
bool wait_for_all(std::vector<std::unique_ptr<Framed>>& ds, const std::map<std::string, Pose>& T_world,
                  double budget_s, const std::vector<std::string>& ids, Tolerance tol = {}) {
  const double t0 = steady();
  while (steady() - t0 < budget_s) {
    bool all = true;
    for (auto& d : ds) {
      const json st = d->state();
      for (const auto& peer : ids) {
        if (peer == d->id()) continue;
        auto r = result_of(st, peer);
        if (!r) { all = false; continue; }
        const Pose gt = T_world.at(d->id()).inverse() * T_world.at(peer);
        const Pose T = pose_of((*r)["T_own_peer"]);
        if (frame::translation_error(gt, T) > tol.t_m || frame::rotation_error_deg(gt, T) > tol.r_deg) all = false;
      }
    }
    if (all) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
  }
  return false;
}

// Checks accuracy, prints the figures (bytes per merge, latency, CPU, memory), stops every
// daemon with SIGTERM and checks that each exits cleanly within 2 s.
// `optional`: robots whose missing T12 is reported rather than failed (a published one must
// still be accurate: a wrong merge always fails).
void check_and_stop(std::vector<std::unique_ptr<Framed>>& ds, const std::map<std::string, Pose>& T_world,
                    const std::vector<std::string>& ids, const std::string& label, Tolerance tol = {},
                    const std::set<std::string>& optional = {}) {
  for (auto& d : ds) {
    const json st = d->state();
    for (const auto& peer : ids) {
      if (peer == d->id()) continue;
      auto r = result_of(st, peer);
      const bool may_miss = optional.count(peer) || optional.count(d->id());
      if (!r && may_miss) {
        std::printf("[%s] %s <- %s: no T12 (issue #4 target not met for this pair)\n", label.c_str(),
                    d->id().c_str(), peer.c_str());
        continue;
      }
      EXPECT_TRUE(r.has_value()) << label << ": " << d->id() << " has no T12 for " << peer << "\n" << d->log();
      if (!r) continue;
      const Pose gt = T_world.at(d->id()).inverse() * T_world.at(peer);
      const Pose T = pose_of((*r)["T_own_peer"]);
      const double te = frame::translation_error(gt, T), re = frame::rotation_error_deg(gt, T);
      std::printf("[%s] %s <- %s: %s%s%s  t_err %.3f m  r_err %.3f deg\n", label.c_str(), d->id().c_str(),
                  peer.c_str(), (*r)["status"].get<std::string>().c_str(), (*r)["via"] == "" ? "" : " via ",
                  (*r)["via"].get<std::string>().c_str(), te, re);
      EXPECT_LT(te, tol.t_m) << label << ": " << d->id() << " <- " << peer;
      EXPECT_LT(re, tol.r_deg) << label << ": " << d->id() << " <- " << peer;
    }
    for (const auto& m : st["merges"]) {
      if (m["status"] != "merged") continue;
      const double bytes = m["descriptor_bytes"].get<double>() + m["submap_bytes"].get<double>();
      // Whole-map size for comparison: the peer's map points as int16 xyz (6 bytes a point).
      const double whole = m["peer_map_points"].get<double>() * 6.0;
      std::printf("[%s] merge %s <- %s (%s): %.0f ms event-to-T12, %.1f KiB (descriptors %.1f + spheres %.1f) "
                  "vs whole map %.1f KiB\n",
                  label.c_str(), d->id().c_str(), m["peer"].get<std::string>().c_str(),
                  m["trigger"].get<std::string>().c_str(), m["latency_ms"].get<double>(), bytes / 1024,
                  m["descriptor_bytes"].get<double>() / 1024, m["submap_bytes"].get<double>() / 1024, whole / 1024);
    }
    const auto [cpu, mib] = d->cpu_and_peak_mib();
    std::printf("[%s] %s: CPU %.1f s, peak RSS %.0f MiB, %s keyframes, %s map points\n", label.c_str(),
                d->id().c_str(), cpu, mib, st.is_object() ? st["keyframes"].dump().c_str() : "?",
                st.is_object() ? st["map_points"].dump().c_str() : "?");
  }
  for (auto& d : ds) {
    const auto [secs, code] = d->terminate();
    std::printf("[%s] %s stopped in %.0f ms (exit %d)\n", label.c_str(), d->id().c_str(), secs * 1000, code);
    EXPECT_LT(secs, 2.0) << d->id() << " did not stop within 2 s of SIGTERM";
    EXPECT_EQ(code, 0) << d->id() << " did not exit cleanly\n" << d->log();
  }
}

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
