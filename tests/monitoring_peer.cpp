// Helper process of test_monitoring and tests/cli_swarm.sh: a FRAME participant that
// publishes plausible samples of every FRAME topic, so that a monitor (a participant with
// no FRAME types compiled in, or `frame echo`) has writers to discover and samples to read.
//   monitoring_peer <backend> <domain> <shared_memory 0|1> <robot> [period_ms] [batches]
// Every period: a status, a 10-keyframe descriptor batch (until `batches` were sent; 0 = no
// limit), a sphere request, a sphere chunk, a merge result of <robot> about "peer-x", a
// keyframe. Prints READY once started; exits when stdin closes or after 60 s.
// Loopback only (the default interfaces).
#include "transport/submap_codec.hpp"
#include "transport/transport.hpp"

#include <poll.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

using namespace frame::transport;

namespace {

Pose12 rigid_pose(double yaw, double x, double y) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c, -s, 0, x, s, c, 0, y, 0, 0, 1, 0.5};
}

bool stdin_closed() {
  pollfd p{0, POLLIN, 0};
  if (poll(&p, 1, 0) <= 0) return false;
  char buf[64];
  return read(0, buf, sizeof buf) <= 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: monitoring_peer <backend> <domain> <shared_memory 0|1> <robot> [period_ms] [batches]\n");
    return 2;
  }
  TransportConfig c;
  c.backend = argv[1];
  c.domain_id = std::atoi(argv[2]);
  c.shared_memory = std::atoi(argv[3]) != 0;
  const std::string robot = argv[4];
  const int period_ms = argc > 5 ? std::atoi(argv[5]) : 200;
  const long batches = argc > 6 ? std::atol(argv[6]) : 0;
  c.participant_name = "monitoring_peer-" + robot;
  auto t = make_transport(c);
  t->start(Handlers{});
  std::printf("READY\n");
  std::fflush(stdout);

  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  uint32_t n = 0;
  while (std::chrono::steady_clock::now() < end && !stdin_closed()) {
    try {
      Status s;
      s.robot_id = robot;
      s.version = "0.1.0";
      s.descriptor_backend = "fourier_v2";
      s.keyframes = 10 * n;
      s.map_points = 1000 * n;
      s.instance = 0x1234abcd5678ef00ull;
      s.stamp = 1765650000.0 + n;
      t->publish(s);
      if (batches == 0 || n < batches) {
        DescriptorBatch b;
        b.robot_id = robot;
        b.batch = n;
        b.backend = "fourier_v2";
        for (int k = 0; k < 10; ++k) {
          KeyframeDescriptorMsg kf;
          kf.keyframe = static_cast<int32_t>(10 * n + static_cast<uint32_t>(k));
          kf.position = {0.5f * static_cast<float>(kf.keyframe), 0.0f, 0.0f};
          kf.rotation = {0.0f, 0.0f, 0.0f, 1.0f};
          kf.q_offset = 0.25f + 0.001f * static_cast<float>(k);
          kf.q_codes.assign(64, 0);
          b.keyframes.push_back(std::move(kf));
        }
        t->publish(b);
      }
      SubmapRequest r;
      r.requester = robot;
      r.responder = "peer-x";
      r.request_id = n;
      r.keyframe = 3;
      r.radius = 10.0f;
      t->publish(r);
      frame::Cloud cloud;
      for (int i = 0; i < 300; ++i)
        cloud.emplace_back(static_cast<float>(i % 10), static_cast<float>(i / 10 % 10) - 5.0f, 0.25f);
      SubmapRequest reply_to = r;
      reply_to.requester = "peer-x", reply_to.responder = robot;
      for (const auto& chunk : encode_submap(cloud, Eigen::Vector3d(1, 0, 0), 10.0f, reply_to)) t->publish(chunk);
      MergeResultMsg m;
      m.robot_id = robot;
      m.peer_id = "peer-x";
      m.status = "merged";
      m.T_own_peer = rigid_pose(M_PI / 2, 12.0, -3.0);
      m.own_keyframe = 7;
      m.peer_keyframe = 9;
      m.fitness = 0.9;
      m.rmse_m = 0.05;
      m.inlier_ratio = 0.7;
      m.min_eigenvalue = 120.0;
      m.stamp = 1765650001.5;
      t->publish(m);
      KeyframeMsg kf;
      kf.robot_id = robot;
      kf.keyframe = static_cast<int32_t>(n);
      kf.pose = rigid_pose(0, n, 0);
      kf.stamp = 1765650002.0 + n;
      kf.xyz.assign(3 * 100, 1.0f);
      t->publish(kf);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "monitoring_peer: %s\n", e.what());
    }
    ++n;
    std::this_thread::sleep_for(std::chrono::milliseconds(period_ms));
  }
  t->stop();
  return 0;
}
