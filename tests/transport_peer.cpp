// Helper process of test_transport_dds (the other end of a two-process test).
//   transport_peer <backend> <domain> echo      : republish every received message with the
//       robot id (requester for submap messages) prefixed "echo-", until stdin closes.
//   transport_peer <backend> <domain> history <tag> : publish the descriptor history of
//       robot "<tag>" (3 batches, one of 200 keyframes) and two merge results, print READY,
//       keep serving them (transient-local) until stdin closes.
// Always bound to loopback (the default interfaces). Exits by itself after 30 s.
#include <poll.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "test_transport_common.hpp"

using namespace frame::test;

namespace {

void wait_for_stdin_eof(int seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
  while (std::chrono::steady_clock::now() < end) {
    pollfd p{0, POLLIN, 0};
    if (poll(&p, 1, 100) > 0) {
      char buf[64];
      if (read(0, buf, sizeof buf) <= 0) return;
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: transport_peer <backend> <domain> echo|history [tag]\n");
    return 2;
  }
  TransportConfig c;
  c.backend = argv[1];
  c.domain_id = std::atoi(argv[2]);
  c.participant_name = "transport_peer";
  c.subscribe_keyframes = true;
  const std::string mode = argv[3];
  auto t = make_transport(c);
  Transport* tp = t.get();
  Handlers h;
  if (mode == "echo") {
    h.on_descriptors = [tp](const DescriptorBatch& m, const Origin&) { auto e = m; e.robot_id = "echo-" + m.robot_id; safe([&] { tp->publish(e); }); };
    h.on_status = [tp](const Status& m, const Origin&) { auto e = m; e.robot_id = "echo-" + m.robot_id; safe([&] { tp->publish(e); }); };
    h.on_submap_request = [tp](const SubmapRequest& m, const Origin&) { auto e = m; e.requester = "echo-" + m.requester; safe([&] { tp->publish(e); }); };
    h.on_submap_chunk = [tp](const SubmapChunk& m, const Origin&) { auto e = m; e.requester = "echo-" + m.requester; safe([&] { tp->publish(e); }); };
    h.on_merge_result = [tp](const MergeResultMsg& m, const Origin&) { auto e = m; e.robot_id = "echo-" + m.robot_id; safe([&] { tp->publish(e); }); };
    h.on_keyframe = [tp](const KeyframeMsg& m, const Origin&) { auto e = m; e.robot_id = "echo-" + m.robot_id; safe([&] { tp->publish(e); }); };
  }
  t->start(h);
  if (mode == "history") {
    const std::string tag = argc > 4 ? argv[4] : "peer";
    t->publish(sample_batch(tag, 0, 200));
    t->publish(sample_batch(tag, 1, 5));
    t->publish(sample_batch(tag, 2, 5));
    t->publish(sample_merge(tag, "robot-b"));
    t->publish(sample_merge(tag, "robot-c"));
  }
  std::printf("READY\n");
  std::fflush(stdout);
  wait_for_stdin_eof(30);
  t->stop();
  return 0;
}
