// A stop during a long merge: the merge ends at its next step (MergeCancelled, checked
// before each candidate, confirmation and the refinement), the stop returns within framed's
// grace (framed_main.cpp: 1.8 s before a forced exit), and nothing is published, recorded
// or stored as "no overlap".
//
// The long merge: one peer keyframe whose sphere every candidate shares (a sphere crosses
// the network once a merge), so that after that one reply the merge is pure compute, many
// candidates long. A merge abandoned only at its next sphere request (the old behaviour)
// computed every one of them after the stop: seconds.
#include "core/pipeline/merge.hpp"
#include "daemon/daemon.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/submap_codec.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <random>
#include <thread>

using namespace frame;
using namespace frame::daemon;

namespace {

// framed's stop grace (daemon/framed_main.cpp kStopGraceMs): a stop past it is a forced exit.
constexpr double kStopGraceS = 1.8;
// Own keyframes, each a candidate for the one peer keyframe: 6 m apart, more than the
// candidates' spreading distance (CandidateConfig::min_separation_m, 5 m).
constexpr int kOwnKeyframes = 16;
constexpr double kKeyframeSpacingM = 6.0;
// Points of the peer's sphere: a candidate's fit on them takes 0.1-0.3 s here (2 cores,
// loaded), so that the merge after the stop is seconds long and one step a fraction of the grace.
constexpr int kSpherePoints = 6000;

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

Pose at(double x) {
  Pose T = Pose::Identity();
  T.translation() = Eigen::Vector3d(x, 0, 0);
  return T;
}

// A room of 16 x 12 x 3 m, its walls, floor and ceiling sampled every 0.1 m, seen from its
// centre: every own keyframe sees the same, so every own q is a near neighbour of the peer's.
Cloud room_scan() {
  Cloud c;
  constexpr double kStep = 0.1, hx = 8.0, hy = 6.0, z0 = -1.0, z1 = 2.0;
  for (double x = -hx; x <= hx; x += kStep)
    for (double z = z0; z <= z1; z += kStep) {
      c.emplace_back(x, -hy, z);
      c.emplace_back(x, hy, z);
    }
  for (double y = -hy; y <= hy; y += kStep)
    for (double z = z0; z <= z1; z += kStep) {
      c.emplace_back(-hx, y, z);
      c.emplace_back(hx, y, z);
    }
  for (double x = -hx; x <= hx; x += 2 * kStep)
    for (double y = -hy; y <= hy; y += 2 * kStep) {
      c.emplace_back(x, y, z0);
      c.emplace_back(x, y, z1);
    }
  return c;
}

SensorInfo room_sensor() {
  SensorInfo s;
  s.beams = 32;
  s.vfov_min_deg = -30;
  s.vfov_max_deg = 30;
  s.estimated = false;
  return s;
}

// The peer's sphere: points scattered through a 10 m ball, no surface the own rooms hold,
// so that no candidate passes and the merge tries every one (none settles it early).
Cloud scattered_sphere(const Eigen::Vector3d& centre, double r, int n) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-r, r);
  Cloud c;
  while (static_cast<int>(c.size()) < n) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng));
    if (p.norm() <= r) c.push_back((centre + p).cast<float>());
  }
  return c;
}

// Candidates: one for each own keyframe (neighbors_per_query, max_candidates, max_refined).
MergeConfig long_merge_config() {
  MergeConfig m;
  m.candidates.neighbors_per_query = kOwnKeyframes;
  m.candidates.max_candidates = kOwnKeyframes;
  m.verify.max_refined = kOwnKeyframes;
  return m;
}

// A participant that publishes one keyframe's descriptor as robot "slow" and answers the
// sphere requests addressed to it from the test's thread (answer_next()).
struct SlowPeer {
  std::unique_ptr<transport::Transport> t;
  std::mutex m;
  std::condition_variable cv;
  std::deque<transport::SubmapRequest> requests;
  std::atomic<int> results_heard{0};

  explicit SlowPeer(int domain) {
    transport::TransportConfig c;
    c.backend = "inproc";
    c.domain_id = domain;
    t = transport::make_transport(c);
    transport::Handlers h;
    h.on_submap_request = [this](const transport::SubmapRequest& r, const transport::Origin&) {
      if (r.responder != "slow") return;
      std::lock_guard<std::mutex> l(m);
      requests.push_back(r);
      cv.notify_all();
    };
    h.on_merge_result = [this](const transport::MergeResultMsg&, const transport::Origin&) { ++results_heard; };
    t->start(h);
  }
  ~SlowPeer() { t->stop(); }

  // Waits for the next sphere request and answers it with `sphere` and `w`. False on timeout.
  bool answer_next(const Cloud& sphere, const Eigen::Vector3d& centre, const std::vector<float>& w, double timeout_s) {
    transport::SubmapRequest r;
    {
      std::unique_lock<std::mutex> l(m);
      if (!cv.wait_for(l, std::chrono::duration<double>(timeout_s), [&] { return !requests.empty(); })) return false;
      r = requests.front();
      requests.pop_front();
    }
    auto chunks = transport::encode_submap(sphere, centre, r.radius, r);
    transport::attach_w(chunks.front(), w);
    for (const auto& c : chunks) t->publish(c);
    return true;
  }
};

}  // namespace

// The hook itself: a merge asked to stop after its first sphere returns Cancelled at the
// next step, having fitted at most the candidate in progress; without the hook the same
// merge tries every candidate (so the check above can fail).
TEST(DaemonStop, MergeMapsEndsAtItsNextStepWhenCancelled) {
  const auto backend = make_descriptor_backend(DescriptorConfig{});
  const SensorInfo s = room_sensor();
  const Cloud scan = room_scan();
  RobotMap own;
  for (int k = 0; k < kOwnKeyframes; ++k) {
    own.keyframes.push_back({k, at(k * kKeyframeSpacingM), backend->compute(scan, at(k * kKeyframeSpacingM), s)});
    own.map.insert(scan, at(k * kKeyframeSpacingM));
  }
  const std::vector<KeyframeDescriptor> peer{{0, Pose::Identity(), backend->compute(scan, Pose::Identity(), s)}};
  const Cloud sphere = scattered_sphere(Eigen::Vector3d::Zero(), 10.0, kSpherePoints);
  const MergeConfig config = long_merge_config();

  int requests = 0;
  std::atomic<bool> stop{false};
  const SphereRequest request = [&](int, double) -> std::optional<Cloud> {
    ++requests;
    stop = true;  // the stop comes while the first sphere is being fitted
    return sphere;
  };
  const MergeCancelled cancelled = [&] { return stop.load(); };
  const MergeOutcome m = merge_maps(own, peer, request, *backend, config, {}, cancelled);
  EXPECT_EQ(m.status, MergeStatus::Cancelled);
  EXPECT_STREQ(to_string(m.status), "cancelled");
  EXPECT_EQ(requests, 1);
  EXPECT_LE(m.candidates_tried, 1);
  EXPECT_TRUE(m.T_own_peer.isApprox(Pose::Identity()));

  requests = 0;
  const MergeOutcome full = merge_maps(own, peer, request, *backend, config);
  EXPECT_EQ(full.status, MergeStatus::NoOverlap) << describe(full.decision);
  EXPECT_GE(full.candidates_tried, kOwnKeyframes / 2) << "the merge was not long: the check above proves nothing";
  std::printf("cancelled after %d candidate(s); uncancelled: %d candidates in %.0f ms\n", m.candidates_tried,
              full.candidates_tried, full.timing.total_ms);
}

// The daemon: stop() while a merge computes returns within the grace and publishes nothing.
TEST(DaemonStop, StopDuringALongMergeIsPromptAndPublishesNothing) {
  static std::atomic<int> next{400};
  const int domain = next++;
  DaemonConfig c;
  c.robot_id = "a";
  c.transport.backend = "inproc";
  c.transport.domain_id = domain;
  c.daemon.status_period_s = 0.1;
  c.daemon.batch_period_s = 0.1;
  c.daemon.batch_size = 5;
  c.daemon.min_keyframes = 1;
  c.daemon.submap_timeout_s = 5.0;
  c.merge = long_merge_config();
  auto a = std::make_unique<Daemon>(c, transport::make_transport(c.transport));
  std::atomic<int> merges_finished{0};
  a->set_on_merge([&](const MergeRecord&) { ++merges_finished; });
  a->start();
  const SensorInfo s = room_sensor();
  const Cloud scan = room_scan();
  for (int k = 0; k < kOwnKeyframes; ++k) a->add_keyframe(scan, at(k * kKeyframeSpacingM), k, &s);
  ASSERT_TRUE(a->wait_ingested(60.0));

  SlowPeer slow(domain);
  const auto backend = make_descriptor_backend(c.merge.descriptor);
  const Descriptor d = backend->compute(scan, Pose::Identity(), s);
  transport::DescriptorBatch b = transport::encode_descriptor_batch({{0, Pose::Identity(), d}});
  b.robot_id = "slow";
  b.backend = backend->name();
  transport::Status st;
  st.robot_id = "slow";
  st.version = FRAME_VERSION;
  st.descriptor_backend = backend->name();
  st.instance = 1;
  st.keyframes = 1;
  slow.t->publish(st);
  slow.t->publish(b);

  // The merge's one sphere request, answered; the stop comes while it computes.
  ASSERT_TRUE(slow.answer_next(scattered_sphere(Eigen::Vector3d::Zero(), 10.0, kSpherePoints), Eigen::Vector3d::Zero(), d.w,
                               30.0))
      << "no sphere request: the merge did not start";
  const auto t_stop = std::chrono::steady_clock::now();
  a->stop();
  const double stop_s = seconds_since(t_stop);
  std::printf("stop() during the merge returned in %.0f ms\n", stop_s * 1000);
  EXPECT_LT(stop_s, kStopGraceS) << "a stop during a merge took longer than framed's grace";
  EXPECT_EQ(merges_finished.load(), 0) << "a merge cut short by the stop was reported as finished";
  EXPECT_TRUE(a->results().empty()) << "a merge cut short by the stop left a result";
  EXPECT_TRUE(a->merge_log().empty()) << "a merge cut short by the stop was recorded";
  EXPECT_EQ(a->stats().merges, 0u);
  EXPECT_EQ(slow.results_heard.load(), 0) << "a merge cut short by the stop was published";
}
