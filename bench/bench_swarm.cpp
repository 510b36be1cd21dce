// Ten peers against one daemon (issue #9 part 8): real `framed` processes on loopback DDS.
//   BM_TenPeersOneDaemon/P   one target daemon and P peer daemons started together; manual
//                            time = wall time until the target holds an accurate T12 for
//                            every peer (manual time, one iteration).
//   counters                 event_to_t12_median_ms (the peer's first message -> T12 of
//                            the first `merged` record a peer: descriptors + latency),
//                            bytes_per_merge_median_kib / _max_kib (a target merge's
//                            descriptor_bytes + submap_bytes, every merge), peer_map_over_merge_min
//                            (the peer map at 6 B a point over those bytes, the smallest),
//                            target_cpu_s (user + system, /proc/PID/stat), target_rss_mib
//                            (VmHWM), latency_median_ms / latency_max_ms (the target's
//                            event-to-T12 of its first `merged` record a peer), merged
//                            (peers with an accurate T12 at the end), sphere_requests_served.
//                            <phase>_median_ms: the same records' breakdown (results.json
//                            breakdown_ms: discovery, descriptors, queue, spheres, compute).
//                            event_to_t12_max_ms: the largest of those; direct_merges: how
//                            many peers have a `merged` record (the others' T12 was
//                            composed through a peer before a direct merge ended).
//                            start_to_t12_median_ms / _max_ms: every peer, merged or
//                            composed: the start of all daemons -> the target first holds
//                            an accurate T12 for it (results.json polled every 100 ms).
//                            merges_given_up: first merges the target gave up for
//                            waiting peers (daemon/peers.hpp should_give_up).
//   BM_TenPeersOneDaemon/2 is the three-daemon swarm (issue 12's event-to-T12), /5 six.
// The robots: one simulated route (vlp16, 1 m keyframes); the target replays all of it, each
// peer a disjoint stretch, so that every peer overlaps the target and no two peers overlap
// (what the target does is what is measured). Vendors: the target on Fast DDS, the peers
// alternate Fast DDS and Cyclone (FRAME_BENCH_VENDORS=fastdds|cyclonedds|mixed).
// framed is looked up next to this binary (../daemon/framed) or in $FRAMED. The daemons log
// at $FRAME_BENCH_LOG_LEVEL (warn); $FRAME_BENCH_KEEP keeps their logs and state after a
// run that succeeded (a failed one always keeps them).
//
// THE NETWORK RULE: every daemon is bound to loopback (interfaces: [lo]); the domain id
// derives from the pid.
#include "bench/bench_main.hpp"
#include "core/common/types.hpp"
#include "sim/simulate.hpp"
#include "tests/process_probe.hpp"

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace fs = std::filesystem;
using json = nlohmann::json;
using frame::test::process_usage;
using frame::test::ProcessUsage;
using frame::test::read_results_json;

namespace {

constexpr int kKeyframesPerPeer = 20;   // one peer's stretch of the route (keyframes, 1 m each)
constexpr double kRateHz = 20.0;        // replay speed (keyframes/s)
constexpr int kMinKeyframes = 10;       // below a peer's stretch, so that merges start early
constexpr double kBudgetS = 240.0;      // wall budget of one run
// The whole peer map on the wire for scale: int16 x y z, 6 B a point (issue 12).
constexpr double kBytesPerMapPoint = 6.0;
constexpr double kTolT = 0.10, kTolRdeg = 0.5;  // an accurate T12 (tests/test_daemon_swarm.cpp)
constexpr int kPollMs = 100;            // results.json polling: the resolution of start_to_t12

double steady() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string framed_path() {
  if (const char* e = std::getenv("FRAMED")) return e;
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return (self.parent_path().parent_path() / "daemon" / "framed").string();
}

class Daemon {
 public:
  Daemon(const std::string& id, const std::string& backend, const fs::path& seq, size_t first, size_t last,
         int domain, const fs::path& dir)
      : state_(dir / ("state_" + id)) {
    const fs::path cfg = dir / (id + ".yaml");
    const char* level = std::getenv("FRAME_BENCH_LOG_LEVEL");
    std::ofstream(cfg) << "robot_id: " << id << "\nstate_dir: " << state_.string()
                       << "\nlog_level: " << (level ? level : "warn") << "\n"
                       << "network: {backend: " << backend << ", domain_id: " << domain << ", interfaces: [lo]}\n"
                       << "input: {source: replay, sequence: " << seq.string() << ", rate_hz: " << kRateHz
                       << ", first: " << first << ", last: " << last << "}\n"
                       << "daemon: {status_period_s: 0.5, batch_period_s: 0.5, min_keyframes: " << kMinKeyframes
                       << ", remerge_growth: 0.5, peer_timeout_s: 20, submap_timeout_s: 5}\n";
    const std::string exe = framed_path(), log = (dir / (id + ".log")).string();
    std::vector<std::string> args{exe, "--config", cfg.string()};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    const int rc = posix_spawn(&pid_, exe.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw std::runtime_error("cannot start " + exe);
  }
  ~Daemon() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGTERM);
    for (int i = 0; i < 300; ++i) {
      if (::waitpid(pid_, nullptr, WNOHANG) == pid_) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
  }
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Reaps the process once it has ended (its pid is then never signalled again).
  bool running() {
    if (pid_ > 0 && ::waitpid(pid_, nullptr, WNOHANG) == pid_) pid_ = -1;
    return pid_ > 0;
  }
  json state() const { return read_results_json(state_); }

  // CPU seconds (user + system) and peak resident memory (MiB) from /proc.
  std::pair<double, double> cpu_and_peak_mib() const {
    const ProcessUsage u = process_usage(pid_);
    return {u.cpu_s, u.peak_mib};
  }

 private:
  fs::path state_;
  pid_t pid_ = -1;
};

// Peers and the target share one map frame (one route): an accurate T12 is the identity.
bool accurate(const json& r) {
  if (!(r["status"] == "merged" || r["status"] == "composed")) return false;
  const auto& T = r["T_own_peer"];  // 4x4 row-major (daemon/transform_json.hpp)
  if (!T.is_array() || T.size() != 4) return false;
  frame::Pose P = frame::Pose::Identity();
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) P.matrix()(i, j) = T[i][j].get<double>();
  const frame::Pose I = frame::Pose::Identity();
  return frame::translation_error(I, P) <= kTolT && frame::rotation_error_deg(I, P) <= kTolRdeg;
}

int accurate_peers(const json& st, const std::vector<std::string>& peers) {
  if (!st.is_object()) return 0;
  int n = 0;
  for (const auto& p : peers)
    for (const auto& r : st["results"])
      if (r["peer_id"] == p && accurate(r)) { ++n; break; }
  return n;
}

void BM_TenPeersOneDaemon(benchmark::State& state) {
  const int peers = static_cast<int>(state.range(0));
  if (!fs::exists(framed_path())) {
    state.SkipWithError(("framed not found at " + framed_path() + " (set FRAMED)").c_str());
    return;
  }
  const char* v = std::getenv("FRAME_BENCH_VENDORS");
  const std::string vendors = v ? v : "mixed";
  const fs::path dir = fs::temp_directory_path() / ("frame_bench_swarm_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  frame::sim::SimConfig c;
  c.robots = 1;
  c.keyframes = peers * kKeyframesPerPeer;
  c.seed = 13;
  c.sensors = {"vlp16"};
  c.platforms = {"ground"};
  frame::sim::write_simulation(frame::sim::plan_simulation(c), (dir / "sim").string());
  const fs::path seq = dir / "sim" / "robot1";
  const int domain = 100 + static_cast<int>(::getpid() % 120);

  for (auto _ : state) {
    std::vector<std::string> ids;
    std::vector<std::unique_ptr<Daemon>> ds;
    const double t0 = steady();
    ds.push_back(std::make_unique<Daemon>("target", "fastdds", seq, 0, static_cast<size_t>(c.keyframes), domain, dir));
    for (int p = 0; p < peers; ++p) {
      const std::string backend =
          vendors == "mixed" ? (p % 2 ? "cyclonedds" : "fastdds") : vendors;
      ids.push_back("peer" + std::to_string(p + 1));
      ds.push_back(std::make_unique<Daemon>(ids.back(), backend, seq, static_cast<size_t>(p * kKeyframesPerPeer),
                                            static_cast<size_t>((p + 1) * kKeyframesPerPeer), domain, dir));
    }
    double done = -1;
    bool alive = true;
    // When the target first held an accurate T12 (merged or composed) for each peer, from
    // the start of all daemons, seen by polling its results.json.
    std::map<std::string, double> t12_at;
    while (steady() - t0 < kBudgetS) {
      for (auto& d : ds) alive = alive && d->running();
      if (!alive) break;
      const json now_st = ds[0]->state();
      for (const auto& p : ids)
        if (!t12_at.count(p) && accurate_peers(now_st, {p}) == 1) t12_at[p] = steady() - t0;
      if (accurate_peers(now_st, ids) == peers) { done = steady() - t0; break; }
      std::this_thread::sleep_for(std::chrono::milliseconds(kPollMs));
    }
    const json st = ds[0]->state();
    const auto [cpu, mib] = ds[0]->cpu_and_peak_mib();
    std::vector<double> lat, event;
    // The event-to-T12 breakdown of the same records (daemon/daemon.hpp MergeBreakdown).
    const char* phases[] = {"discovery", "descriptors", "queue", "spheres", "compute"};
    std::map<std::string, std::vector<double>> phase_ms;
    const json merges = st.is_object() && st.contains("merges") ? st["merges"] : json::array();
    std::vector<double> merge_kib, map_ratio;  // bytes of each merge (descriptors + spheres), vs the peer map
    // Every merge of the target, in order (stderr): where the time of the failed first
    // attempts went, which the first merged record's breakdown sums into "descriptors".
    for (const auto& m : merges) {
      const json b = m.value("breakdown_ms", json::object());
      const double desc_b = m.value("descriptor_bytes", 0.0), sphere_b = m.value("submap_bytes", 0.0);
      std::fprintf(stderr, "  %s %-10s %-9s own %3d peer %3d kf  latency %5.0f ms  (discovery %.0f + descriptors %.0f; "
                   "queue %.0f + spheres %.0f + compute %.0f ms; %d spheres)  %.1f KiB (descriptors %.1f + spheres "
                   "%.1f), peer map %.0f KiB\n",
                   m.value("peer", "?").c_str(), m.value("status", "?").c_str(), m.value("trigger", "?").c_str(),
                   m.value("own_keyframes", 0), m.value("peer_keyframes", 0), m.value("latency_ms", 0.0),
                   b.value("discovery", 0.0), b.value("descriptors", 0.0), b.value("queue", 0.0),
                   b.value("spheres", 0.0), b.value("compute", 0.0), m.value("sphere_requests", 0),
                   (desc_b + sphere_b) / 1024, desc_b / 1024, sphere_b / 1024,
                   m.value("peer_map_points", 0.0) * kBytesPerMapPoint / 1024);
      merge_kib.push_back((desc_b + sphere_b) / 1024);
      // The peer's map size is its last Status's (none yet at a first merge: not counted).
      if (desc_b + sphere_b > 0 && m.value("peer_map_points", 0.0) > 0) map_ratio.push_back(m.value("peer_map_points", 0.0) * kBytesPerMapPoint / (desc_b + sphere_b));
    }
    for (const auto& p : ids)
      for (const auto& m : merges)
        if (m["peer"] == p && m["status"] == "merged") {
          lat.push_back(m["latency_ms"].get<double>());
          // The event (the peer's first message) to T12: descriptors + queue + spheres + compute.
          if (m.contains("breakdown_ms"))
            event.push_back(m["breakdown_ms"].value("descriptors", 0.0) + m["latency_ms"].get<double>());
          if (m.contains("breakdown_ms"))
            for (const char* ph : phases) phase_ms[ph].push_back(m["breakdown_ms"].value(ph, 0.0));
          break;
        }
    std::vector<double> from_start;
    for (const auto& [p, t] : t12_at) from_start.push_back(t * 1000.0);
    std::sort(from_start.begin(), from_start.end());
    std::sort(lat.begin(), lat.end());
    std::sort(event.begin(), event.end());
    std::sort(merge_kib.begin(), merge_kib.end());
    std::sort(map_ratio.begin(), map_ratio.end());
    state.counters["bytes_per_merge_median_kib"] = merge_kib.empty() ? 0.0 : merge_kib[merge_kib.size() / 2];
    state.counters["bytes_per_merge_max_kib"] = merge_kib.empty() ? 0.0 : merge_kib.back();
    state.counters["peer_map_over_merge_min"] = map_ratio.empty() ? 0.0 : map_ratio.front();
    state.counters["event_to_t12_median_ms"] = event.empty() ? 0.0 : event[event.size() / 2];
    state.counters["event_to_t12_max_ms"] = event.empty() ? 0.0 : event.back();
    state.counters["direct_merges"] = static_cast<double>(event.size());
    state.counters["start_to_t12_median_ms"] = from_start.empty() ? 0.0 : from_start[from_start.size() / 2];
    state.counters["start_to_t12_max_ms"] = from_start.empty() ? 0.0 : from_start.back();
    for (auto& [ph, v] : phase_ms) {
      std::sort(v.begin(), v.end());
      state.counters[ph + std::string("_median_ms")] = v.empty() ? 0.0 : v[v.size() / 2];
    }
    state.SetIterationTime(done > 0 ? done : kBudgetS);
    state.counters["merged"] = accurate_peers(st, ids);
    state.counters["target_cpu_s"] = cpu;
    state.counters["target_rss_mib"] = mib;
    state.counters["latency_median_ms"] = lat.empty() ? 0.0 : lat[lat.size() / 2];
    state.counters["latency_max_ms"] = lat.empty() ? 0.0 : lat.back();
    state.counters["merges_given_up"] =
        st.is_object() && st.contains("stats") ? st["stats"].value("merges_given_up", 0.0) : 0.0;
    state.counters["sphere_requests_served"] =
        st.is_object() && st.contains("stats") ? st["stats"].value("sphere_requests_served", 0.0) : 0.0;
    if (!alive) state.SkipWithError("a daemon ended by itself (logs in the bench's temp directory)");
    else if (done < 0) state.SkipWithError("the target did not merge with every peer within the budget");
  }
  if (!state.error_occurred() && !std::getenv("FRAME_BENCH_KEEP")) fs::remove_all(dir);
  else std::fprintf(stderr, "logs kept in %s\n", dir.c_str());
}

}  // namespace

// Arg 2: the three-daemon swarm of issue 12's event-to-T12 figure; 5: the six-daemon one
// (more peers than merge workers: the queue); 10: issue 9's ten peers.
BENCHMARK(BM_TenPeersOneDaemon)->Arg(2)->Arg(5)->Arg(10)->Iterations(1)->UseManualTime()->Unit(benchmark::kSecond);

FRAME_BENCHMARK_MAIN()
