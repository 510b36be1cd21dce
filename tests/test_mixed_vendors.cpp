// Mixed-vendor swarms: the configurations in which libfastrtps 2.9.1 aborted at
// OutputTrafficManager.hpp:87 (`it != collection_.end()`) before the Fast DDS participant
// stopped keeping remote multicast locators (transport/README.md, "Mixed vendors"):
//   * 4 Fast DDS + 2 Cyclone daemons started together (every pair must merge);
//   * 1 Fast DDS + 2 Cyclone daemons started together;
//   * Cyclone participants joining 0.3 s after a Fast DDS one (daemons, and bare transports:
//     a Fast DDS echo process must relay what two Cyclone participants publish).
// Each asserts that no process ended by itself (an abort is SIGABRT) AND that the merges or
// the deliveries happened. Without the fix every one of them aborted the Fast DDS process.
//
// THE NETWORK RULE: every participant is bound to loopback (interfaces: [lo], the default)
// and the domain id is derived from the pid, so that parallel runs do not meet.
#include "test_domain.hpp"
#include "sim/simulate.hpp"
#include "swarm_harness.hpp"
#include "test_transport_common.hpp"

#include <gtest/gtest.h>

#include <dds/dds.h>
#include <poll.h>

#include "frame.h"  // Cyclone's generated C types (build/idl/cyclone, through frame_idl_cyclone)
#include "transport/cyclone/cyclone_transport.hpp"
#include "transport/topics.hpp"

#include <filesystem>
#include <map>
#include <thread>

namespace fs = std::filesystem;
using frame::Pose;
using namespace frame::test::swarm;

namespace {

// A domain of this process alone (test_domain.hpp), one per case.
int mixed_domain(int case_index) { return frame::test::claim_domain(1000 + case_index); }

// The delay of the report: a Cyclone participant that joins 0.3 s after a Fast DDS one.
constexpr double kJoinDelayS = 0.3;
// Replay speed and keyframes: small maps that merge in seconds, so that six daemons fit a
// 2-core CI (min_keyframes below the overlap of consecutive robots: 0.4 x 60 = 24).
constexpr int kKeyframes = 60;
constexpr double kRateHz = 20.0;
constexpr int kMinKeyframes = 20;
// Wall budgets until every pair holds (s): here six daemons took 13-30 s and three 6-8 s on
// the shared 2-core machine; about three times that, for a loaded CI.
constexpr double kBudgetSixS = 90.0;
constexpr double kBudgetThreeS = 60.0;
// Bare transports: deliveries take well under a second on loopback (s).
constexpr double kDeliveryBudgetS = 15.0;

class MixedVendors : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::exists(framed_path())) GTEST_SKIP() << framed_path() << " not built";
    dir_ = fs::temp_directory_path() / ("frame_mixed_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
    else std::printf("logs kept in %s\n", dir_.c_str());
  }

  // `n` robots, consecutive ones sharing 40 % of their route (robot i and i+2 are composed
  // through i+1). One LiDAR model for all: the vendors are under test here, not the sensors.
  std::map<std::string, Pose> simulate(int n, uint64_t seed) {
    frame::sim::SimConfig c;
    c.robots = n;
    c.keyframes = kKeyframes;
    c.seed = seed;
    c.sensors = {"vlp16"};
    c.overlap = 0.4;
    const auto sim = frame::sim::plan_simulation(c);
    frame::sim::write_simulation(sim, (dir_ / "sim").string());
    return frame::sim::read_ground_truth((dir_ / "sim").string());
  }

  // Starts one daemon a vendor in order, `delay_s` apart; waits for every pair; checks.
  void run(const std::vector<std::string>& vendors, double delay_s, int case_index, double budget_s,
           const std::string& label) {
    const auto T_world = simulate(static_cast<int>(vendors.size()), 13);
    std::vector<std::string> ids;
    for (size_t i = 0; i < vendors.size(); ++i) ids.push_back("robot" + std::to_string(i + 1));
    Daemons ds;
    const double t0 = steady();
    for (size_t i = 0; i < vendors.size(); ++i) {
      if (i > 0 && delay_s > 0) std::this_thread::sleep_for(std::chrono::duration<double>(delay_s));
      ds.push_back(std::make_unique<Framed>(RobotSpec{ids[i], vendors[i], (dir_ / "sim" / ids[i]).string()},
                                            mixed_domain(case_index), dir_, kRateHz, kMinKeyframes));
    }
    const bool ok = wait_for_all(ds, T_world, budget_s, ids);
    std::printf("[%s] every pair within tolerance: %s after %.1f s\n", label.c_str(), ok ? "yes" : "NO",
                steady() - t0);
    EXPECT_TRUE(ok) << label << ": not every daemon published an accurate T12 for every peer in time";
    check_and_stop(ds, T_world, ids, label);
  }

  fs::path dir_;
};

}  // namespace

TEST_F(MixedVendors, FourFastDdsTwoCycloneEveryPairMerges) {
  run({"fastdds", "cyclonedds", "fastdds", "fastdds", "cyclonedds", "fastdds"}, 0.0, 0, kBudgetSixS,
      "4fast+2cyclone");
}

TEST_F(MixedVendors, OneFastDdsTwoCycloneStartedTogether) {
  run({"fastdds", "cyclonedds", "cyclonedds"}, 0.0, 1, kBudgetThreeS, "1fast+2cyclone");
}

TEST_F(MixedVendors, CycloneJoinsShortlyAfterFastDds) {
  run({"fastdds", "cyclonedds", "cyclonedds"}, kJoinDelayS, 2, kBudgetThreeS, "cyclone+0.3s");
}

// ---- bare transports: the Fast DDS process must live and relay -----------------------------
// (tests/CMakeLists.txt defines FRAME_TRANSPORT_PEER when tests/transport_peer is built.)
#ifdef FRAME_TRANSPORT_PEER

namespace {

// tests/transport_peer in a child process; stdin closed = stop; its wait status is kept.
class PeerProcess {
 public:
  PeerProcess(const std::string& backend, int domain, const std::string& mode, const std::string& tag = "") {
    // Close-on-exec: another child must not inherit this one's stdin (it would never see EOF).
    int in[2], out[2];
    if (pipe2(in, O_CLOEXEC) != 0 || pipe2(out, O_CLOEXEC) != 0) throw std::runtime_error("pipe");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, in[0], 0);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    posix_spawn_file_actions_addclose(&fa, in[1]);
    posix_spawn_file_actions_addclose(&fa, out[0]);
    const std::string dom = std::to_string(domain);
    std::vector<std::string> args{FRAME_TRANSPORT_PEER, backend, dom, mode};
    if (!tag.empty()) args.push_back(tag);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int rc = posix_spawn(&pid_, FRAME_TRANSPORT_PEER, &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    ::close(in[0]);
    ::close(out[1]);
    if (rc != 0) throw std::runtime_error("cannot start " FRAME_TRANSPORT_PEER);
    stdin_ = in[1];
    stdout_ = out[0];
  }
  ~PeerProcess() {
    stop();
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::close(stdout_);
  }
  bool ready(double seconds = 10) {
    std::string got;
    const double end = steady() + seconds;
    while (steady() < end) {
      pollfd p{stdout_, POLLIN, 0};
      if (poll(&p, 1, 100) > 0) {
        char buf[64];
        const ssize_t n = ::read(stdout_, buf, sizeof buf);
        if (n <= 0) return false;
        got.append(buf, static_cast<std::size_t>(n));
        if (got.find("READY") != std::string::npos) return true;
      }
    }
    return false;
  }
  // True while the process runs (it is reaped, and its status kept, once it has ended).
  bool running() {
    if (pid_ > 0 && ::waitpid(pid_, &status_, WNOHANG) == pid_) pid_ = -1;
    return pid_ > 0;
  }
  // Closes stdin (the peer stops itself) and waits up to `seconds`; the wait status, or
  // nullopt when it had to be killed.
  std::optional<int> stop(double seconds = 5) {
    if (stdin_ >= 0) {
      ::close(stdin_);
      stdin_ = -1;
    }
    const double end = steady() + seconds;
    while (running() && steady() < end) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (running()) return std::nullopt;
    return status_;
  }
  std::string describe(int status) const {
    if (WIFEXITED(status)) return "exited " + std::to_string(WEXITSTATUS(status));
    if (WIFSIGNALED(status)) return "killed by signal " + std::to_string(WTERMSIG(status));
    return "status " + std::to_string(status);
  }

 private:
  pid_t pid_ = -1;
  int stdin_ = -1, stdout_ = -1, status_ = 0;
};

// A Cyclone participant with one reader (frame/merge_result) and no writer: a passive
// listener, e.g. a viewer. It gives Fast DDS a reader whose participant has no writer, so
// that the unicast locator the Fast DDS writer's directed heartbeat goes to is never learnt
// through a matched writer: without the fix, the second Cyclone reader on a Fast DDS
// writer aborts the Fast DDS process whatever the timing.
class CycloneListener {
 public:
  explicit CycloneListener(int domain) {
    frame::transport::TransportConfig c;  // default interfaces: loopback only
    c.domain_id = domain;
    const std::string xml = frame::transport::cyclone_config_xml(c);
    domain_ = dds_create_domain(static_cast<dds_domainid_t>(domain), xml.c_str());
    if (domain_ < 0) throw std::runtime_error("dds_create_domain failed");
    const dds_entity_t pp = dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
    if (pp < 0) throw std::runtime_error("dds_create_participant failed");
    const dds_entity_t topic =
        dds_create_topic(pp, &frame_idl_MergeResult_desc, frame::transport::kTopicMergeResult, nullptr, nullptr);
    if (topic < 0) throw std::runtime_error("dds_create_topic failed");
    dds_qos_t* q = dds_create_qos();  // transport/topics.hpp merge_qos(): reliable, transient-local, keep-last 1
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(5));
    dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1);
    reader_ = dds_create_reader(pp, topic, q, nullptr);
    dds_delete_qos(q);
    if (reader_ < 0) throw std::runtime_error("dds_create_reader failed");
  }
  ~CycloneListener() { dds_delete(domain_); }
  CycloneListener(const CycloneListener&) = delete;
  CycloneListener& operator=(const CycloneListener&) = delete;

  // Takes what has arrived; returns true once a result published by `robot` is among it.
  bool seen(const std::string& robot) {
    void* samples[16] = {nullptr};
    dds_sample_info_t infos[16];
    const dds_return_t n = dds_take(reader_, samples, infos, 16, 16);
    for (dds_return_t i = 0; i < n; ++i)
      if (infos[i].valid_data) seen_.insert(static_cast<const frame_idl_MergeResult*>(samples[i])->robot_id);
    if (n > 0) dds_return_loan(reader_, samples, n);
    return seen_.count(robot) > 0;
  }

 private:
  dds_entity_t domain_ = 0, reader_ = 0;
  std::set<std::string> seen_;
};

bool has_robot(const std::vector<frame::test::DescriptorBatch>& v, const std::string& robot) {
  for (const auto& b : v)
    if (b.robot_id == robot) return true;
  return false;
}

}  // namespace

// A Fast DDS echo process; 0.3 s later a Cyclone process publishing a descriptor history;
// this process is a second Cyclone participant (two Cyclone readers on every topic). The Fast
// DDS process must still run and must have relayed both Cyclone participants' batches.
TEST(MixedVendorsTransport, FastDdsRelaysTwoCycloneParticipantsJoiningLater) {
  const int domain = mixed_domain(3);
  const std::string a = "cyc-a-" + std::to_string(::getpid()), b = "cyc-b-" + std::to_string(::getpid());
  PeerProcess fast("fastdds", domain, "echo");
  ASSERT_TRUE(fast.ready()) << "the Fast DDS peer did not start";
  std::this_thread::sleep_for(std::chrono::duration<double>(kJoinDelayS));
  PeerProcess cyc("cyclonedds", domain, "history", a);
  ASSERT_TRUE(cyc.ready()) << "the Cyclone peer did not start";

  frame::test::TransportConfig c;
  c.backend = "cyclonedds";
  c.domain_id = domain;
  c.participant_name = "test_mixed_vendors";
  frame::test::Collector got;
  auto t = frame::test::make_transport(c);
  t->start(got.handlers());
  // Both echoes: of the other Cyclone process's history and of this process's own batch.
  const double t0 = steady();
  bool both = false;
  while (!both && steady() - t0 < kDeliveryBudgetS) {
    t->publish(frame::test::sample_batch(b, 0, 5));
    both = got.wait([&] { return has_robot(got.descriptors, "echo-" + a) && has_robot(got.descriptors, "echo-" + b); },
                    1.0);
    if (!fast.running()) break;
  }
  const bool alive = fast.running();
  t->stop();
  const auto st = fast.stop();
  EXPECT_TRUE(alive) << "the Fast DDS process ended while two Cyclone participants were on the domain";
  ASSERT_TRUE(st.has_value()) << "the Fast DDS process did not stop when asked";
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << "the Fast DDS process " << fast.describe(*st);
  EXPECT_TRUE(both) << "the Fast DDS process did not relay both Cyclone participants' descriptor batches";
  const auto cst = cyc.stop();
  EXPECT_TRUE(cst && WIFEXITED(*cst) && WEXITSTATUS(*cst) == 0) << "the Cyclone peer did not exit cleanly";
}
// A Fast DDS echo process and a Cyclone process publishing merge results; then a passive
// Cyclone listener joins (after discovery has settled, so that the Cyclone process's reader
// is the first one on every Fast DDS writer). The listener must receive the Fast DDS echo
// of the Cyclone process's results, and the Fast DDS process must live.
TEST(MixedVendorsTransport, FastDdsServesAPassiveCycloneListener) {
  const int domain = mixed_domain(4);
  const std::string a = "cyc-" + std::to_string(::getpid());
  PeerProcess fast("fastdds", domain, "echo");
  ASSERT_TRUE(fast.ready()) << "the Fast DDS peer did not start";
  PeerProcess cyc("cyclonedds", domain, "history", a);
  ASSERT_TRUE(cyc.ready()) << "the Cyclone peer did not start";
  // Discovery of the Cyclone process by Fast DDS takes well under a second on loopback.
  std::this_thread::sleep_for(std::chrono::seconds(1));
  CycloneListener listener(domain);
  const double t0 = steady();
  bool got = false;
  while (!got && steady() - t0 < kDeliveryBudgetS && fast.running()) {
    got = listener.seen("echo-" + a);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const bool alive = fast.running();
  const auto st = fast.stop();
  EXPECT_TRUE(alive) << "the Fast DDS process ended when a passive Cyclone listener joined";
  ASSERT_TRUE(st.has_value()) << "the Fast DDS process did not stop when asked";
  EXPECT_TRUE(WIFEXITED(*st) && WEXITSTATUS(*st) == 0) << "the Fast DDS process " << fast.describe(*st);
  EXPECT_TRUE(got) << "the listener did not receive the Fast DDS process's merge results";
}
#endif  // FRAME_TRANSPORT_PEER
