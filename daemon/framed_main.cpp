// framed: the FRAME daemon, one a robot (systemd/framed@.service runs one per config).
// Reads its YAML config, starts the transport and the keyframe source, merges with every
// peer it discovers, and stops cleanly on SIGTERM/SIGINT within 2 s. Type=notify: READY=1
// once the transport is up, WATCHDOG=1 from the main loop, STATUS= with progress.
#include "config/config.hpp"
#include "core/common/memory_policy.hpp"
#include "core/common/thread_policy.hpp"
#include "core/io/exit_codes.hpp"
#include "core/io/sequence.hpp"
#include "daemon/daemon.hpp"
#include "daemon/preflight.hpp"
#include "daemon/replay.hpp"
#include "daemon/ros2_bridge.hpp"

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <thread>

namespace {

// A stop (SIGTERM/SIGINT) gets this long to join every thread before the process ends itself
// with kExitForcedStop: within systemd's patience (TimeoutStopSec, systemd/framed@.service),
// and results are persisted whenever they change, so nothing but the threads is cut.
constexpr int kStopGraceMs = 1800;

struct Options {
  std::string config;
  std::string log_level;
  std::string robot_id;
  int domain = -1;
  std::string backend;
  std::string sequence;
  double rate_hz = 0.0;
  std::string state_dir;
  bool check = false;
  double run_for_s = 0.0;
};

// Command-line overrides: the swarm test and the demo run the example configs with a test
// domain and temporary directories without editing them.
void apply(const Options& o, frame::DaemonConfig& c) {
  if (!o.log_level.empty()) c.log_level = o.log_level;
  if (!o.robot_id.empty()) {
    c.robot_id = o.robot_id;
    c.transport.participant_name = "framed-" + o.robot_id;
    c.transport.robot_id = o.robot_id;  // secured: the partition it publishes in
  }
  if (o.domain >= 0) c.transport.domain_id = o.domain;
  if (!o.backend.empty()) c.transport.backend = o.backend;
  if (!o.sequence.empty()) {
    c.input.source = "replay";
    c.input.sequence = o.sequence;
    c.transport.subscribe_keyframes = false;
  }
  if (o.rate_hz > 0) c.input.rate_hz = o.rate_hz;
  if (!o.state_dir.empty()) c.state_dir = o.state_dir;
}

void notify(const std::string& s) { sd_notify(0, s.c_str()); }

}  // namespace

int main(int argc, char** argv) {
  // GICP and the descriptors share the CPU with SLAM and other daemons: idle workers sleep.
  frame::ensure_passive_wait(argv);
  frame::retain_freed_memory();  // a merge's buffers are reused, not faulted in again
  CLI::App app{"framed: the FRAME map-merging daemon (one a robot).", "framed"};
  app.set_version_flag("--version", std::string("framed ") + FRAME_VERSION);
  app.footer(frame::exit_codes_help());
  Options o;
  app.add_option("--config,-c", o.config, "Robot config (YAML, see config/SCHEMA.md)")->required();
  app.add_option("--log-level", o.log_level, "Override log_level: trace debug info warn error critical off");
  app.add_option("--robot-id", o.robot_id, "Override robot_id");
  app.add_option("--domain", o.domain, "Override network.domain_id")->check(CLI::Range(0, 232));
  app.add_option("--backend", o.backend, "Override network.backend (fastdds, cyclonedds, inproc)");
  app.add_option("--sequence", o.sequence, "Replay this sequence directory (sets input.source: replay)");
  app.add_option("--rate", o.rate_hz, "Override input.rate_hz");
  app.add_option("--state-dir", o.state_dir, "Override state_dir");
  app.add_flag("--check-config", o.check,
               "Print the effective config and exit: 2 if invalid or if its network section does not fit this host "
               "(an interface without an IPv4 address); the replay sequence is opened at start");
  app.add_option("--run-for", o.run_for_s, "Stop by itself after this many seconds (0 = until SIGTERM)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? frame::kExitOk : frame::kExitBadInput;
  }

  // Signals are taken synchronously by the main thread: block them before any thread starts
  // so that every thread inherits the mask.
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGTERM);
  sigaddset(&sigs, SIGINT);
  sigaddset(&sigs, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);

  auto logger = spdlog::stderr_color_mt("framed");
  spdlog::set_default_logger(logger);
  spdlog::set_pattern("[%Y-%m-%d %H:%M:%S.%e] [%n] [%^%l%$] %v");

  frame::DaemonConfig config;
  try {
    config = frame::load_config(o.config);
    apply(o, config);
    // What the file names on this host (interfaces, peers): bad config, exit 2, not a fault at start.
    frame::daemon::check_network(config, o.config);
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    notify("STATUS=bad config");
    return frame::kExitBadInput;
  }
  if (o.check) {
    std::cout << frame::to_yaml(config);
    return frame::kExitOk;
  }
  spdlog::set_level(spdlog::level::from_str(config.log_level));
  // Every line at once: journald, `tail -f` and the demo read the log as it happens (the
  // daemon logs events, not per-point chatter, so this costs nothing).
  spdlog::flush_on(spdlog::level::trace);
  // Each daemon logs under its robot id.
  auto robot_logger = logger->clone(config.robot_id);
  spdlog::set_default_logger(robot_logger);

  // The replay sequence is opened at start, not by --check-config: a config is checked where
  // it is written, and its sequence may be mounted only where it runs.
  try {
    if (o.sequence.empty()) frame::daemon::check_input(config, o.config);
    else frame::daemon::check_input(config, "framed command line", "--sequence");
  } catch (const frame::ConfigError& e) {
    spdlog::critical("{}", e.what());
    notify("STATUS=bad config");
    return frame::kExitBadInput;
  }

  std::unique_ptr<frame::daemon::Daemon> daemon;
  std::unique_ptr<frame::daemon::Replay> replay;
  std::unique_ptr<frame::daemon::Ros2Bridge> ros2;
  try {
    daemon = std::make_unique<frame::daemon::Daemon>(config, frame::transport::make_transport(config.transport));
    if (config.input.source == "replay") replay = std::make_unique<frame::daemon::Replay>(*daemon, config.input);
    daemon->start();
    if (replay) replay->start();
    // After the daemon: a Cyclone bridge on FRAME's own domain joins the domain it created.
    if (config.ros2.enabled) {
      ros2 = std::make_unique<frame::daemon::Ros2Bridge>(*daemon, config);
      ros2->start();
    }
  } catch (const frame::InputError& e) {
    spdlog::critical("{}", e.what());
    return frame::kExitBadInput;
  } catch (const std::exception& e) {
    spdlog::critical("cannot start: {}", e.what());
    return frame::kExitRuntime;
  }
  notify("READY=1");
  spdlog::info("ready: input {}, state {}", config.input.source, config.state_dir.empty() ? "(none)" : config.state_dir);

  uint64_t watchdog_usec = 0;
  const bool watchdog = sd_watchdog_enabled(0, &watchdog_usec) > 0;
  const double tick_s = watchdog ? std::min(1.0, watchdog_usec / 2e6) : 1.0;
  const auto started = std::chrono::steady_clock::now();
  bool replay_logged = false;
  while (true) {
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(tick_s);
    ts.tv_nsec = static_cast<long>((tick_s - static_cast<double>(ts.tv_sec)) * 1e9);
    const int sig = sigtimedwait(&sigs, nullptr, &ts);
    if (sig == SIGTERM || sig == SIGINT) {
      spdlog::info("{}: stopping", sig == SIGTERM ? "SIGTERM" : "SIGINT");
      break;
    }
    if (sig == SIGHUP) spdlog::info("SIGHUP: nothing to reload (restart the unit to apply a new config)");
    if (watchdog) notify("WATCHDOG=1");
    const auto st = daemon->stats();
    const size_t n_results = daemon->results().size();
    notify("STATUS=" + std::to_string(st.keyframes) + " keyframes, " + std::to_string(st.map_points) +
           " map points, " + std::to_string(daemon->peers().size()) + " peers, " + std::to_string(n_results) +
           " results");
    if (replay && replay->done() && !replay_logged) {
      replay_logged = true;
      spdlog::info("replay done; still serving peers");
    }
    const double up = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    if (o.run_for_s > 0 && up >= o.run_for_s) {
      spdlog::info("--run-for {} s reached: stopping", o.run_for_s);
      break;
    }
  }

  notify("STOPPING=1");
  const auto t_stop = std::chrono::steady_clock::now();
  // A last resort so that a stop never hangs past systemd's patience. It is a forced stop,
  // not a clean one, and its exit code says so.
  std::atomic<bool> stopped{false};
  std::thread guard([&] {
    constexpr int kPollMs = 10;
    for (int i = 0; i < kStopGraceMs / kPollMs && !stopped; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(kPollMs));
    if (!stopped) {
      spdlog::error("stop is taking longer than {} ms: exiting now (exit {}, forced stop)", kStopGraceMs,
                    static_cast<int>(frame::kExitForcedStop));
      spdlog::default_logger()->flush();
      std::_Exit(frame::kExitForcedStop);
    }
  });
  if (replay) replay->stop();
  if (ros2) ros2->stop();
  ros2.reset();  // its participant goes before the daemon's transport (a shared Cyclone domain)
  daemon->stop();
  stopped = true;
  guard.join();
  spdlog::info("stopped in {:.0f} ms",
               std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_stop).count());
  return frame::kExitOk;
}
