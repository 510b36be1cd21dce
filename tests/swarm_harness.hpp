// What the multi-process daemon tests share (test_daemon_swarm, test_mixed_vendors): a
// `framed` child process with its own config, log and state directory; waiting until every
// daemon holds an accurate T12 for every peer; the final accuracy check and clean stop.
//
// THE NETWORK RULE: every config written here binds DDS to loopback (interfaces: [lo]);
// the callers derive the domain id from their pid so that parallel runs do not meet.
#pragma once

#include "config/config.hpp"
#include "core/common/types.hpp"
#include "process_probe.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace frame::test::swarm {

namespace fs = std::filesystem;
using json = nlohmann::json;

// The requirement for simulated robots (exact ground truth).
struct Tolerance {
  double t_m = 0.10, r_deg = 0.5;
};

inline std::string framed_path() { return std::string(FRAME_BINARY_DIR) + "/daemon/framed"; }

inline double steady() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct RobotSpec {
  std::string id;
  std::string backend;   // fastdds | cyclonedds
  std::string sequence;
  size_t first = 0, last = SIZE_MAX;
};

class Framed {
 public:
  Framed(const RobotSpec& r, int domain, const fs::path& dir, double rate_hz, int min_keyframes)
      : id_(r.id), backend_(r.backend) {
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
  Framed(const Framed&) = delete;
  Framed& operator=(const Framed&) = delete;

  const std::string& id() const { return id_; }
  const std::string& backend() const { return backend_; }
  std::string log() const {
    std::ifstream in(log_);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

  // The wait status once the process has ended by itself (reaped here, so that its pid is
  // never signalled again); nullopt while it runs.
  std::optional<int> ended() {
    if (pid_ > 0) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        ended_ = status;
      }
    }
    return ended_;
  }
  // "running", "exited N", "killed by signal N (SIGABRT = 6: an assert or abort())".
  std::string describe_end() {
    const auto s = ended();
    if (!s) return "running";
    if (WIFEXITED(*s)) return "exited " + std::to_string(WEXITSTATUS(*s));
    if (WIFSIGNALED(*s)) return "killed by signal " + std::to_string(WTERMSIG(*s));
    return "ended with status " + std::to_string(*s);
  }

  json state() const { return read_results_json(state_); }

  // CPU seconds (user + system) and peak resident memory (MiB) from /proc.
  std::pair<double, double> cpu_and_peak_mib() const {
    const ProcessUsage u = process_usage(pid_);
    return {u.cpu_s, u.peak_mib};
  }

  // SIGTERM; returns the seconds it took to exit and its exit status (-1 when it had to be
  // killed or had already ended by itself).
  std::pair<double, int> terminate() {
    const double t0 = steady();
    if (ended()) return {0.0, -1};
    ::kill(pid_, SIGTERM);
    int status = 0;
    while (steady() - t0 < 5.0) {
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        ended_ = status;
        return {steady() - t0, WIFEXITED(status) ? WEXITSTATUS(status) : -1};
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return {steady() - t0, -1};
  }

 private:
  std::string id_, backend_;
  fs::path state_, log_;
  pid_t pid_ = -1;
  std::optional<int> ended_;
};

using Daemons = std::vector<std::unique_ptr<Framed>>;

// T_own_peer as results.json holds it: the 4x4 transform shape (daemon/transform_json.hpp).
inline Pose pose_of(const json& T44) {
  Pose T = Pose::Identity();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = T44.at(r).at(c).get<double>();
  return T;
}

// Result of `robot` about `peer` when it is merged or composed.
inline std::optional<json> result_of(const json& state, const std::string& peer) {
  if (!state.is_object()) return std::nullopt;
  for (const auto& r : state["results"])
    if (r["peer_id"] == peer && (r["status"] == "merged" || r["status"] == "composed")) return r;
  return std::nullopt;
}

// Every daemon that ended by itself, as a failure naming it, its end and its log.
inline void expect_all_running(Daemons& ds, const std::string& label) {
  for (auto& d : ds)
    EXPECT_FALSE(d->ended().has_value()) << label << ": " << d->id() << " (" << d->backend() << ") "
                                         << d->describe_end() << " before the end of the test\n"
                                         << d->log();
}

// Waits until every daemon has a result within tolerance for every peer (a result that
// is off is reported at the end, not waited out: it may still be replaced by a better one).
// Gives up at once when a daemon has ended by itself (it will never merge again).
inline bool wait_for_all(Daemons& ds, const std::map<std::string, Pose>& T_world, double budget_s,
                         const std::vector<std::string>& ids, Tolerance tol = {}) {
  const double t0 = steady();
  while (steady() - t0 < budget_s) {
    bool all = true;
    for (auto& d : ds) {
      if (d->ended()) return false;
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

// Checks that no daemon ended by itself, checks accuracy, prints the figures (bytes per
// merge, latency, CPU, memory), stops every daemon with SIGTERM and checks that each exits
// cleanly within 2 s.
// `optional`: robots whose missing T12 is reported rather than failed (a published one must
// still be accurate: a wrong merge always fails).
inline void check_and_stop(Daemons& ds, const std::map<std::string, Pose>& T_world,
                           const std::vector<std::string>& ids, const std::string& label, Tolerance tol = {},
                           const std::set<std::string>& optional = {}) {
  expect_all_running(ds, label);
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
    if (st.is_object() && st.contains("merges")) {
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
    }
    const auto [cpu, mib] = d->cpu_and_peak_mib();
    std::printf("[%s] %s (%s): CPU %.1f s, peak RSS %.0f MiB, %s keyframes, %s map points\n", label.c_str(),
                d->id().c_str(), d->backend().c_str(), cpu, mib, st.is_object() ? st["keyframes"].dump().c_str() : "?",
                st.is_object() ? st["map_points"].dump().c_str() : "?");
  }
  for (auto& d : ds) {
    if (d->ended()) continue;  // reported above
    const auto [secs, code] = d->terminate();
    std::printf("[%s] %s stopped in %.0f ms (exit %d)\n", label.c_str(), d->id().c_str(), secs * 1000, code);
    EXPECT_LT(secs, 2.0) << d->id() << " did not stop within 2 s of SIGTERM";
    EXPECT_EQ(code, 0) << d->id() << " did not exit cleanly\n" << d->log();
  }
}

}  // namespace frame::test::swarm
