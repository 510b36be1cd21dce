// One simulated robot's daemon over a given (secured) transport, shared by
// tests/test_security.cpp and tests/security_peer.cpp (which runs the other robot in its
// own process: Cyclone 0.10 refuses a second identity's writers in a domain one process
// already holds a secured participant of, "Not Allowed By Security").
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <thread>

#include "config/config.hpp"
#include "daemon/daemon.hpp"
#include "daemon/peers.hpp"
#include "sim/simulate.hpp"

namespace frame::test {

// The same two robots in every process (seeded): robot1 (vlp16) and robot2 (os1-64).
inline sim::SimOutput secured_swarm_sim() {
  sim::SimConfig sc;
  sc.robots = 2;
  sc.keyframes = 120;
  sc.seed = 13;
  sc.sensors = {"vlp16", "os1-64"};
  sc.overlap = 0.4;
  return sim::simulate(sc);
}

struct SecuredMerge {
  bool merged = false;
  std::string peer;
  double t_err_m = -1, r_err_deg = -1, seconds = -1;  // against the simulation's ground truth
};

// Runs robot `index` of `simout` until it has a merged result (or `timeout_s`), then
// keeps it running `linger_s` more so that its peer can finish too.
inline SecuredMerge run_secured_daemon(const sim::SimOutput& simout, size_t index,
                                       const transport::TransportConfig& tc, double timeout_s,
                                       double linger_s) {
  const auto& rb = simout.robots[index];
  DaemonConfig c;
  c.robot_id = rb.name;
  c.transport = tc;
  c.daemon.status_period_s = 0.2;
  c.daemon.batch_period_s = 0.2;
  c.daemon.min_keyframes = 120;  // merge once the whole sequence is in
  const auto t0 = std::chrono::steady_clock::now();
  daemon::Daemon d(c, transport::make_transport(c.transport));
  d.start();
  for (size_t k = 0; k < rb.scans.size(); ++k) {
    const SensorInfo si = rb.lidar.sensor_info();
    d.add_keyframe(rb.scans[k].points, rb.poses[k], rb.times[k], &si);
  }
  SecuredMerge out;
  const auto end = t0 + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < end && !out.merged) {
    for (const auto& r : d.results()) {
      if (r.status != "merged") continue;
      int peer = -1;
      for (size_t i = 0; i < simout.robots.size(); ++i)
        if (simout.robots[i].name == r.peer_id) peer = static_cast<int>(i);
      if (peer < 0) continue;
      const Pose gt = sim::ground_truth_between(simout, static_cast<int>(index), peer);
      const Pose T = daemon::from_pose12(r.T_own_peer);
      out = {true, r.peer_id, translation_error(gt, T), rotation_error_deg(gt, T),
             std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()};
    }
    if (!out.merged) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(linger_s));
  d.stop();
  return out;
}

}  // namespace frame::test
