// Bytes per merge: `frame merge` (daemon::counted_peer) counts the bytes the daemon's sphere
// server sends for the same requests: same thinning, same coding (transport/submap_codec.hpp).
#include "daemon/sphere_server.hpp"
#include "transport/submap_codec.hpp"

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <thread>

using namespace frame::transport;

// The bytes `frame merge` reports for a sphere (daemon::counted_peer) are the bytes the
// daemon's sphere server sends for the same request: same thinning (a 25 m refinement
// sphere at 0.5 m), same coding.
TEST(BytesPerMerge, FrameMergeCountsWhatTheServerSends) {
  frame::RobotMap peer;
  frame::Cloud walls;  // a 6 m wide, 60 m long tunnel sampled every 5 cm
  for (float x = -30.f; x < 30.f; x += 0.05f)
    for (float s = -3.f; s <= 3.f; s += 0.05f) {
      walls.emplace_back(x, s, -1.5f + 0.02f * std::sin(x));
      walls.emplace_back(x, -3.f, 0.5f * s);
      walls.emplace_back(x, 3.f + 0.05f * std::cos(s), 0.5f * s);
    }
  peer.map.insert(walls);
  for (int k = 0; k < 4; ++k) {
    frame::KeyframeDescriptor kd;
    kd.keyframe = k;
    kd.T_map_sensor.translation() = Eigen::Vector3d(-15.0 + 10.0 * k, 0.3, 0.0);
    peer.keyframes.push_back(kd);
  }
  const frame::MergeConfig config;
  const frame::daemon::SphereServerParams params = frame::daemon::reply_params(config);
  std::size_t counted = 0;
  const frame::SphereRequest request = frame::daemon::counted_peer(peer, params, &counted);

  frame::daemon::SphereSource source;
  source.keyframes = [&] { return peer.keyframes.size(); };
  source.cut = [&](int k, float r) -> std::optional<std::pair<Eigen::Vector3d, frame::Cloud>> {
    const Eigen::Vector3d c = peer.keyframes.at(static_cast<std::size_t>(k)).T_map_sensor.translation();
    return std::make_pair(c, peer.map.sphere(c, r));
  };
  std::mutex m;
  std::vector<SubmapChunk> sent;
  frame::daemon::SphereServer server(params, source, [&](const SubmapChunk& c) {
    std::lock_guard<std::mutex> l(m);
    sent.push_back(c);
  }, spdlog::default_logger()->clone("sphere-test"));
  server.start();
  const std::vector<std::pair<int, double>> asked = {{1, config.sphere.r}, {2, config.sphere.r}, {1, config.sphere.refine_r}};
  uint32_t id = 1;
  std::size_t points = 0;
  for (const auto& [k, r] : asked) {
    ASSERT_TRUE(request(k, r));
    SubmapRequest q;
    q.requester = "requester", q.responder = "responder";  // the ids submap_wire_bytes counts with
    q.request_id = id++, q.keyframe = k, q.radius = static_cast<float>(r);
    server.submit(q);
  }
  for (int i = 0; i < 500 && server.counters().served < asked.size(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  server.stop();
  ASSERT_EQ(server.counters().served, asked.size());
  std::size_t on_wire = 0;
  for (const auto& c : sent) on_wire += wire_bytes(c), points += c.chunk == 0 ? c.total_points : 0;
  std::printf("[ figures ] tunnel spheres r 10, 10, 25: %zu points sent in %zu B (%.2f B a point)\n", points, on_wire,
              static_cast<double>(on_wire) / points);
  EXPECT_EQ(server.counters().bytes_sent, on_wire);
  EXPECT_EQ(counted, on_wire);
  EXPECT_LT(on_wire, points * 3);  // coded: well under the 6 B a point of raw int16
}
