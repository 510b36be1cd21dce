// Wire validation (transport/validate.hpp) and the faults the transport absorbs:
//  - every check of every message: a valid message passes, each forged variant is rejected
//    with the WireCheck expected (enums compared, not strings);
//  - the reassembler attack: forged chunk headers (chunk_count 0xFFFFFFFF, ...) are refused
//    without a large allocation, and the honest reply still assembles;
//  - SubmapClient: a stranger's chunk (wrong responder, or an origin that does not speak for
//    the responder) is refused and counted, the honest reply is returned;
//  - a handler that throws does not end the delivery thread (the next message arrives), on
//    inproc, Fast DDS and Cyclone DDS; the delivery queue is bounded and counts its drops.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <future>
#include <limits>
#include <new>
#include <set>
#include <type_traits>

#include "core/common/pose_check.hpp"
#include "daemon/submap_client.hpp"
#include "test_transport_common.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/dispatcher.hpp"
#include "transport/submap_codec.hpp"
#include "transport/validate.hpp"

// ---- the largest single allocation while `g_track` is set (this binary only) --------------
// GCC cannot see that the replaced operator new below is malloc-based and warns at every
// inlined delete; the pairing is correct.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
namespace {
std::atomic<bool> g_track{false};
std::atomic<std::size_t> g_largest{0};
}  // namespace

void* operator new(std::size_t n) {
  if (g_track.load(std::memory_order_relaxed)) {
    std::size_t cur = g_largest.load();
    while (n > cur && !g_largest.compare_exchange_weak(cur, n)) {
    }
  }
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

using namespace frame::test;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

Pose12 rigid_pose(double yaw, double x, double y, double z) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return Pose12{c, -s, 0, x, s, c, 0, y, 0, 0, 1, z};
}

DescriptorBatch valid_batch() {
  DescriptorBatch b = sample_batch("robot_1", 3, 4, 64);
  b.backend = "fourier";
  return b;
}
Status valid_status() {
  Status s = sample_status("robot_1");
  s.descriptor_backend = "fourier";
  return s;
}
SubmapRequest valid_request() {
  SubmapRequest r = sample_request("robot_1", 9);
  r.responder = "robot-2";
  r.radius = 10.0f;
  return r;
}
SubmapChunk valid_chunk() {
  frame::Cloud cloud;
  for (int i = 0; i < 100; ++i) cloud.emplace_back(0.05f * i, 1.f, -1.f);
  SubmapChunk c = encode_submap(cloud, Eigen::Vector3d(2.5, 1, -1), 10.f, valid_request()).at(0);
  std::vector<float> w(240);
  for (std::size_t i = 0; i < w.size(); ++i) w[i] = 0.004f * static_cast<float>(i);
  frame::transport::attach_w(c, w);
  return c;
}
MergeResultMsg valid_merge() {
  MergeResultMsg m = sample_merge("robot_1", "robot-2");
  m.T_own_peer = rigid_pose(1.2, 35.5, -8.25, 0.3);
  m.via = "";
  return m;
}
MergeResultMsg valid_composed() {
  MergeResultMsg m = valid_merge();
  m.status = "composed";
  m.own_keyframe = m.peer_keyframe = -1;
  m.via = "robot-3,robot_4";
  return m;
}
KeyframeMsg valid_keyframe() {
  KeyframeMsg k = sample_keyframe("robot_1", 1000);
  k.pose = rigid_pose(-0.7, 1, 2, 3);
  return k;
}

template <class Msg>
struct Case {
  const char* name;
  std::function<void(Msg&)> forge;
  WireCheck expected;
};

template <class T>
struct is_struct_sequence : std::false_type {};
template <class T>
struct is_struct_sequence<std::vector<T>> : std::bool_constant<is_wire_struct_v<T>> {};

// Does a rejection's field ("robot_id", "keyframes[].q") name a field of Msg's list in
// transport/messages.hpp? Validation is written by hand, but with the list's names.
template <class Msg>
bool names_a_field(const std::string& path) {
  const std::size_t nested = path.find("[].");
  const std::string head = path.substr(0, nested);
  bool found = false;
  Msg m{};
  for_each_field(m, [&](const char* name, const auto& f) {
    using F = std::decay_t<decltype(f)>;
    if (head != name) return;
    if (nested == std::string::npos) found = true;
    else if constexpr (is_struct_sequence<F>::value)
      found = names_a_field<typename F::value_type>(path.substr(nested + 3));
  });
  return found;
}

template <class Msg>
void expect_cases(const Msg& valid, const std::vector<Case<Msg>>& cases) {
  ASSERT_FALSE(validate(valid)) << describe(*validate(valid));
  for (const auto& c : cases) {
    Msg m = valid;
    c.forge(m);
    const auto r = validate(m);
    ASSERT_TRUE(r) << c.name << ": accepted";
    EXPECT_EQ(r->check, c.expected) << c.name << ": got " << to_string(r->check) << " (" << describe(*r) << ")";
    EXPECT_NE(describe(*r).find(to_string(r->check)), std::string::npos) << describe(*r);
    EXPECT_TRUE(names_a_field<Msg>(r->field)) << c.name << ": field \"" << r->field << "\" is not in the message's list";
  }
}

std::string repeat(char c, std::size_t n) { return std::string(n, c); }

}  // namespace

TEST(WireValidate, CheckNamesAreDistinct) {
  std::set<std::string> names;
  for (int i = 0; i <= static_cast<int>(WireCheck::keyframe_points); ++i) {
    const std::string n = to_string(static_cast<WireCheck>(i));
    EXPECT_NE(n, "unknown") << i;
    EXPECT_TRUE(names.insert(n).second) << n;
  }
  EXPECT_EQ(max_sphere_chunks(WireLimits{}), 64u);  // 2^20 points / 16384 a chunk
}

TEST(WireValidate, RobotIds) {
  const WireLimits l;
  EXPECT_FALSE(validate_robot_id("robot-1_A", "robot_id"));
  EXPECT_FALSE(validate_robot_id(repeat('r', 64), "robot_id"));
  EXPECT_EQ(validate_robot_id("", "robot_id")->check, WireCheck::robot_id);
  const auto too_long = validate_robot_id(repeat('r', 65), "robot_id");
  ASSERT_TRUE(too_long);
  EXPECT_EQ(too_long->check, WireCheck::robot_id);
  EXPECT_EQ(too_long->value, 65);
  EXPECT_EQ(too_long->limit, static_cast<double>(l.max_id_length));
  for (const char* bad : {"robot 1", "robot/1", "r\xc3\xb6" "bot", "echo:robot", "a\nb", "robot.1"}) {
    const auto r = validate_robot_id(bad, "robot_id");
    ASSERT_TRUE(r) << bad;
    EXPECT_EQ(r->check, WireCheck::robot_id_charset) << bad;
  }
  const std::string with_nul("ro\0bot", 6);
  EXPECT_EQ(validate_robot_id(with_nul, "robot_id")->check, WireCheck::robot_id_charset);
}

TEST(WireValidate, DescriptorBatch) {
  using C = Case<DescriptorBatch>;
  expect_cases<DescriptorBatch>(valid_batch(), {
      C{"empty robot id", [](auto& m) { m.robot_id = ""; }, WireCheck::robot_id},
      C{"65-byte robot id", [](auto& m) { m.robot_id = repeat('a', 65); }, WireCheck::robot_id},
      C{"robot id with a slash", [](auto& m) { m.robot_id = "robot/2"; }, WireCheck::robot_id_charset},
      C{"empty backend", [](auto& m) { m.backend = ""; }, WireCheck::backend_name},
      C{"65-byte backend", [](auto& m) { m.backend = repeat('f', 65); }, WireCheck::backend_name},
      C{"backend with a space", [](auto& m) { m.backend = "four ier"; }, WireCheck::backend_name},
      C{"no keyframe", [](auto& m) { m.keyframes.clear(); }, WireCheck::batch_keyframes},
      C{"10001 keyframes", [](auto& m) { m.keyframes.resize(10001, m.keyframes[0]); }, WireCheck::batch_keyframes},
      C{"negative keyframe", [](auto& m) { m.keyframes[2].keyframe = -1; }, WireCheck::keyframe_index},
      C{"keyframe 1e8 + 1", [](auto& m) { m.keyframes[0].keyframe = 100000001; }, WireCheck::keyframe_index},
      C{"NaN origin", [](auto& m) { m.origin[1] = kNaN; }, WireCheck::pose},
      C{"1e30 origin", [](auto& m) { m.origin[0] = 1e30; }, WireCheck::pose},
      C{"NaN in position", [](auto& m) { m.keyframes[1].position[2] = std::nanf(""); }, WireCheck::pose},
      C{"Inf in position", [](auto& m) { m.keyframes[1].position[0] = std::numeric_limits<float>::infinity(); }, WireCheck::pose},
      C{"1e30 position", [](auto& m) { m.keyframes[3].position[1] = 1e30f; }, WireCheck::pose},
      C{"origin + position beyond 1e6 m", [](auto& m) { m.origin[2] = 9.9e5; m.keyframes[2].position[2] = 2e4f; }, WireCheck::pose},
      C{"NaN in rotation", [](auto& m) { m.keyframes[0].rotation[3] = std::nanf(""); }, WireCheck::quaternion},
      C{"zero rotation", [](auto& m) { m.keyframes[0].rotation = {0, 0, 0, 0}; }, WireCheck::quaternion},
      C{"rotation of norm 2", [](auto& m) { for (auto& x : m.keyframes[2].rotation) x *= 2; }, WireCheck::quaternion},
      C{"empty q", [](auto& m) { m.keyframes[0].q_codes.clear(); }, WireCheck::descriptor_size},
      C{"257 codes of q", [](auto& m) { m.keyframes[0].q_codes.resize(257, 3); }, WireCheck::descriptor_size},
      C{"NaN q offset", [](auto& m) { m.keyframes[3].q_offset = std::nanf(""); }, WireCheck::quantised},
      C{"Inf q step", [](auto& m) { m.keyframes[2].q_step = std::numeric_limits<float>::infinity(); }, WireCheck::quantised},
      C{"negative q step", [](auto& m) { m.keyframes[1].q_step = -0.01f; }, WireCheck::quantised},
      C{"q offset beyond 1e6", [](auto& m) { m.keyframes[1].q_offset = 2e6f; }, WireCheck::quantised},
      C{"q codes beyond 1e6 (step)", [](auto& m) { m.keyframes[0].q_step = 1e4f; }, WireCheck::quantised},
  });
  // The limits are what they say: 256 codes of q and 10000 keyframes pass.
  auto b = valid_batch();
  b.keyframes[0].q_codes.resize(256, 0);
  b.keyframes.resize(10000, b.keyframes[0]);
  EXPECT_FALSE(validate(b));
  // A 1e30 translation reports the value and the limit.
  b = valid_batch();
  b.origin[0] = 1e30;
  const auto r = validate(b);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->value, 1e30);
  EXPECT_EQ(r->limit, frame::kMaxPoseTranslationM);
}

TEST(WireValidate, Status) {
  using C = Case<Status>;
  expect_cases<Status>(valid_status(), {
      C{"empty robot id", [](auto& m) { m.robot_id = ""; }, WireCheck::robot_id},
      C{"robot id with a colon", [](auto& m) { m.robot_id = "echo:robot"; }, WireCheck::robot_id_charset},
      C{"65-byte version", [](auto& m) { m.version = repeat('1', 65); }, WireCheck::string_length},
      C{"control byte in version", [](auto& m) { m.version = "0.1\x07"; }, WireCheck::string_length},
      C{"empty backend", [](auto& m) { m.descriptor_backend = ""; }, WireCheck::backend_name},
      C{"NaN stamp", [](auto& m) { m.stamp = kNaN; }, WireCheck::stamp},
      C{"Inf stamp", [](auto& m) { m.stamp = kInf; }, WireCheck::stamp},
      C{"negative stamp", [](auto& m) { m.stamp = -1; }, WireCheck::stamp},
      C{"stamp in year 5000", [](auto& m) { m.stamp = 1e11; }, WireCheck::stamp},
  });
}

TEST(WireValidate, SubmapRequest) {
  using C = Case<SubmapRequest>;
  expect_cases<SubmapRequest>(valid_request(), {
      C{"empty requester", [](auto& m) { m.requester = ""; }, WireCheck::robot_id},
      C{"requester with a space", [](auto& m) { m.requester = "a b"; }, WireCheck::robot_id_charset},
      C{"65-byte responder", [](auto& m) { m.responder = repeat('x', 65); }, WireCheck::robot_id},
      C{"request to oneself", [](auto& m) { m.responder = m.requester; }, WireCheck::self_reference},
      C{"negative keyframe", [](auto& m) { m.keyframe = -5; }, WireCheck::keyframe_index},
      C{"NaN radius", [](auto& m) { m.radius = std::nanf(""); }, WireCheck::radius},
      C{"Inf radius", [](auto& m) { m.radius = std::numeric_limits<float>::infinity(); }, WireCheck::radius},
      C{"zero radius", [](auto& m) { m.radius = 0.f; }, WireCheck::radius},
      C{"negative radius", [](auto& m) { m.radius = -10.f; }, WireCheck::radius},
      C{"501 m radius", [](auto& m) { m.radius = 501.f; }, WireCheck::radius},
  });
  auto r = valid_request();
  r.radius = 500.f;
  EXPECT_FALSE(validate(r));
}

TEST(WireValidate, SubmapChunk) {
  using C = Case<SubmapChunk>;
  const auto reseal = [](SubmapChunk& m) { m.crc32 = chunk_crc32(m.xyz); };
  expect_cases<SubmapChunk>(valid_chunk(), {
      C{"empty requester", [](auto& m) { m.requester = ""; }, WireCheck::robot_id},
      C{"responder with a slash", [](auto& m) { m.responder = "r/2"; }, WireCheck::robot_id_charset},
      C{"reply to oneself", [](auto& m) { m.responder = m.requester; }, WireCheck::self_reference},
      C{"total_points 0xFFFFFFFF", [](auto& m) { m.total_points = 0xFFFFFFFFu; }, WireCheck::total_points},
      C{"total_points 2^20 + 1", [](auto& m) { m.total_points = (1u << 20) + 1; }, WireCheck::total_points},
      C{"chunk_count 0", [](auto& m) { m.chunk_count = 0; }, WireCheck::chunk_count},
      C{"chunk_count 0xFFFFFFFF", [](auto& m) { m.chunk_count = 0xFFFFFFFFu; }, WireCheck::chunk_count},
      C{"more chunks than points", [](auto& m) { m.chunk_count = 101; }, WireCheck::chunk_count},
      C{"65 chunks (largest sphere: 64)", [](auto& m) { m.total_points = 100000; m.chunk_count = 65; }, WireCheck::chunk_count},
      C{"too few chunks for the total", [](auto& m) { m.total_points = 40000; m.chunk_count = 2; }, WireCheck::chunk_count},
      C{"chunk index = count", [](auto& m) { m.chunk_count = 3; m.chunk = 3; }, WireCheck::chunk_index},
      C{"chunk index 0xFFFFFFFF", [](auto& m) { m.chunk = 0xFFFFFFFFu; }, WireCheck::chunk_index},
      C{"xyz not triples", [&](auto& m) { m.xyz.pop_back(); reseal(m); }, WireCheck::chunk_points},
      // xyz longer than the total allows (a coded payload is at most 3 shorts a point).
      C{"more points than the total", [&](auto& m) { m.total_points = static_cast<uint32_t>(m.xyz.size() / 3 - 1); }, WireCheck::chunk_points},
      C{"16385 points in a chunk", [&](auto& m) { m.total_points = 40000; m.chunk_count = 3; m.xyz.resize(3 * 16385, 1); reseal(m); }, WireCheck::chunk_points},
      C{"NaN scale", [](auto& m) { m.scale = std::nanf(""); }, WireCheck::scale},
      C{"zero scale", [](auto& m) { m.scale = 0.f; }, WireCheck::scale},
      C{"negative scale", [](auto& m) { m.scale = -0.001f; }, WireCheck::scale},
      C{"scale finer than 1 mm", [](auto& m) { m.scale = 0.0001f; }, WireCheck::scale},
      C{"1 m scale", [](auto& m) { m.scale = 1.f; }, WireCheck::scale},
      C{"NaN centre", [](auto& m) { m.center[1] = kNaN; }, WireCheck::center},
      C{"1e30 centre", [](auto& m) { m.center[2] = 1e30; }, WireCheck::center},
      C{"w on chunk 1", [](auto& m) { m.chunk_count = 2; m.chunk = 1; }, WireCheck::descriptor_size},
      C{"257 codes of w", [](auto& m) { m.w_codes.resize(257, 9); }, WireCheck::descriptor_size},
      C{"NaN w offset", [](auto& m) { m.w_offset = std::nanf(""); }, WireCheck::quantised},
      C{"Inf w step", [](auto& m) { m.w_step = -std::numeric_limits<float>::infinity(); }, WireCheck::quantised},
      C{"negative w step", [](auto& m) { m.w_step = -1e-3f; }, WireCheck::quantised},
      C{"w codes beyond 1e6", [](auto& m) { m.w_offset = 9.9e5f; m.w_step = 1e3f; }, WireCheck::quantised},
  });
  // A reply without w (a responder with none to give) passes.
  auto bare = valid_chunk();
  bare.w_codes.clear();
  EXPECT_FALSE(validate(bare));
  // The largest sphere allowed: 64 chunks of 16384 points.
  auto c = valid_chunk();
  c.w_codes.clear();  // w rides on chunk 0 only
  c.total_points = 1u << 20;
  c.chunk_count = 64;
  c.chunk = 63;
  c.xyz.assign(3 * 16384, 7);
  c.scale = submap_scale(500.f);
  EXPECT_FALSE(validate(c));
}

TEST(WireValidate, MergeResult) {
  using C = Case<MergeResultMsg>;
  expect_cases<MergeResultMsg>(valid_merge(), {
      C{"empty robot id", [](auto& m) { m.robot_id = ""; }, WireCheck::robot_id},
      C{"peer id with a colon", [](auto& m) { m.peer_id = "x:y"; }, WireCheck::robot_id_charset},
      C{"robot merged with itself", [](auto& m) { m.peer_id = m.robot_id; }, WireCheck::self_reference},
      C{"unknown status", [](auto& m) { m.status = "adopted"; }, WireCheck::status},
      C{"empty status", [](auto& m) { m.status = ""; }, WireCheck::status},
      C{"NaN in T", [](auto& m) { m.T_own_peer[0] = kNaN; }, WireCheck::pose},
      C{"1e30 translation", [](auto& m) { m.T_own_peer[3] = 1e30; }, WireCheck::pose},
      C{"not a rotation", [](auto& m) { m.T_own_peer[1] += 0.5; }, WireCheck::pose},
      C{"own keyframe -2", [](auto& m) { m.own_keyframe = -2; }, WireCheck::keyframe_index},
      C{"peer keyframe 2^31-1", [](auto& m) { m.peer_keyframe = 0x7FFFFFFF; }, WireCheck::keyframe_index},
      C{"NaN fitness", [](auto& m) { m.fitness = kNaN; }, WireCheck::not_finite},
      C{"NaN rmse", [](auto& m) { m.rmse_m = kNaN; }, WireCheck::not_finite},
      C{"Inf inlier ratio", [](auto& m) { m.inlier_ratio = kInf; }, WireCheck::not_finite},
      C{"-Inf min eigenvalue", [](auto& m) { m.min_eigenvalue = -kInf; }, WireCheck::not_finite},
      C{"negative fitness", [](auto& m) { m.fitness = -0.5; }, WireCheck::metric},
      C{"negative rmse", [](auto& m) { m.rmse_m = -0.01; }, WireCheck::metric},
      C{"inlier ratio 1.5", [](auto& m) { m.inlier_ratio = 1.5; }, WireCheck::metric},
      C{"NaN stamp", [](auto& m) { m.stamp = kNaN; }, WireCheck::stamp},
      C{"via on a direct result", [](auto& m) { m.via = "robot-3"; }, WireCheck::via},
  });
  using C2 = Case<MergeResultMsg>;
  expect_cases<MergeResultMsg>(valid_composed(), {
      C2{"composed without via", [](auto& m) { m.via = ""; }, WireCheck::via},
      C2{"empty hop", [](auto& m) { m.via = "robot-3,,robot-4"; }, WireCheck::via},
      C2{"trailing comma", [](auto& m) { m.via = "robot-3,"; }, WireCheck::via},
      C2{"bad hop", [](auto& m) { m.via = "robot-3,ro bot"; }, WireCheck::via},
      C2{"17 hops", [](auto& m) { m.via = "a"; for (int i = 0; i < 16; ++i) m.via += ",a"; }, WireCheck::via},
      C2{"2 kB via", [](auto& m) { m.via = repeat('a', 2000); }, WireCheck::via},
  });
  // No overlap: identity, no keyframes, zero metrics.
  auto n = valid_merge();
  n.status = "no_overlap";
  n.T_own_peer = rigid_pose(0, 0, 0, 0);
  n.own_keyframe = n.peer_keyframe = -1;
  n.fitness = n.rmse_m = n.inlier_ratio = n.min_eigenvalue = 0;
  EXPECT_FALSE(validate(n));
  auto v16 = valid_composed();
  v16.via = "a";
  for (int i = 0; i < 15; ++i) v16.via += ",a";
  EXPECT_FALSE(validate(v16)) << "16 hops are allowed";
}

TEST(WireValidate, Keyframe) {
  using C = Case<KeyframeMsg>;
  expect_cases<KeyframeMsg>(valid_keyframe(), {
      C{"empty robot id", [](auto& m) { m.robot_id = ""; }, WireCheck::robot_id},
      C{"negative keyframe", [](auto& m) { m.keyframe = -1; }, WireCheck::keyframe_index},
      C{"NaN pose", [](auto& m) { m.pose[11] = kNaN; }, WireCheck::pose},
      C{"1e30 translation", [](auto& m) { m.pose[11] = 1e30; }, WireCheck::pose},
      C{"NaN stamp", [](auto& m) { m.stamp = kNaN; }, WireCheck::stamp},
      C{"xyz not triples", [](auto& m) { m.xyz.push_back(1.f); }, WireCheck::keyframe_points},
      C{"2^19 + 1 points", [](auto& m) { m.xyz.assign(3 * ((1u << 19) + 1), 1.f); }, WireCheck::keyframe_points},
  });
  // Missing returns are NaN in organised scans: the points are not checked for finiteness.
  auto k = valid_keyframe();
  k.xyz[4] = std::nanf("");
  EXPECT_FALSE(validate(k));
  k.xyz.clear();
  EXPECT_FALSE(validate(k)) << "an empty scan is the scan pipeline's to report, not malformed";
}

// ---- the reassembler attack -------------------------------------------------------------

TEST(WireValidate, ForgedChunkHeadersAllocateNothingLarge) {
  frame::Cloud cloud;
  for (int i = 0; i < 40000; ++i) cloud.emplace_back(0.0005f * i, std::sin(0.01f * i), std::cos(0.01f * i));
  auto honest = encode_submap(cloud, Eigen::Vector3d(1, 2, 3), 30.f, valid_request());
  ASSERT_EQ(honest.size(), 3u);

  struct Forgery {
    const char* name;
    std::function<void(SubmapChunk&)> forge;
    WireCheck expected;
  };
  const std::vector<Forgery> forgeries = {
      {"chunk_count 0xFFFFFFFF", [](SubmapChunk& c) { c.chunk_count = 0xFFFFFFFFu; }, WireCheck::chunk_count},
      {"chunk_count and chunk 0xFFFFFFFF-1",
       [](SubmapChunk& c) { c.chunk_count = 0xFFFFFFFFu; c.chunk = 0xFFFFFFFEu; }, WireCheck::chunk_count},
      {"total_points 0xFFFFFFFF", [](SubmapChunk& c) { c.total_points = 0xFFFFFFFFu; }, WireCheck::total_points},
      {"both 0xFFFFFFFF",
       [](SubmapChunk& c) { c.total_points = 0xFFFFFFFFu; c.chunk_count = 0xFFFFFFFFu; }, WireCheck::total_points},
      {"chunk_count 1e6 within total 1e6",
       [](SubmapChunk& c) { c.total_points = 1000000; c.chunk_count = 1000000; }, WireCheck::chunk_count},
      {"NaN scale", [](SubmapChunk& c) { c.scale = std::nanf(""); }, WireCheck::scale},
      {"NaN centre", [](SubmapChunk& c) { c.center[0] = kNaN; }, WireCheck::center},
  };
  SubmapReassembler re(honest[0].request_id);
  for (const auto& f : forgeries) {
    SubmapChunk c = honest[1];
    f.forge(c);
    c.crc32 = chunk_crc32(c.xyz);
    g_largest = 0;
    g_track = true;
    SubmapReassembler::Add r = SubmapReassembler::Add::accepted;
    EXPECT_NO_THROW(r = re.add(c)) << f.name;
    g_track = false;
    EXPECT_EQ(r, SubmapReassembler::Add::invalid) << f.name;
    ASSERT_TRUE(re.last_rejection()) << f.name;
    EXPECT_EQ(re.last_rejection()->check, f.expected) << f.name;
    EXPECT_LT(g_largest.load(), 4096u) << f.name << ": allocated " << g_largest.load() << " bytes in one block";
    EXPECT_FALSE(re.started()) << f.name << " started the reassembly";
  }
  EXPECT_EQ(re.rejected(), forgeries.size());
  // The honest reply still assembles, and allocates only for what it carries.
  g_largest = 0;
  g_track = true;
  for (const auto& c : honest) EXPECT_EQ(re.add(c), SubmapReassembler::Add::accepted);
  g_track = false;
  EXPECT_LE(g_largest.load(), 3u * 2u * kMaxChunkPoints) << "more than one chunk's xyz in one block";
  ASSERT_TRUE(re.complete());
  EXPECT_EQ(re.points().size(), cloud.size());
}

// ---- SubmapClient: chunks bound to the request's responder and its participant ----------

TEST(WireValidate, StrangersChunksCannotPoisonAReassembly) {
  using frame::daemon::SubmapClient;
  const Origin honest_origin{"0102030405060708090a0b0c000001c1"};
  const Origin stranger{"ffeeddccbbaa998877665544000001c1"};
  frame::Cloud cloud;
  for (int i = 0; i < 20000; ++i) cloud.emplace_back(0.001f * i, 0.5f, std::sin(0.01f * i));
  frame::Cloud fake{{9.f, 9.f, 9.f}, {8.f, 8.f, 8.f}};

  SubmapClient* client_ptr = nullptr;
  int stranger_chunks = 0;
  auto publish = [&](const SubmapRequest& req) {
    EXPECT_EQ(req.responder, "robot-2");
    // First a stranger answers as robot-2, then the honest robot-2 under another name,
    // then a plausible chunk naming a different responder from the honest participant,
    // then malformed headers from the honest participant; finally the honest reply.
    for (const auto& c : encode_submap(fake, Eigen::Vector3d(9, 9, 9), 10.f, req)) {
      client_ptr->on_chunk(c, stranger);
      ++stranger_chunks;
    }
    auto other = req;
    other.responder = "robot-3";
    for (const auto& c : encode_submap(fake, Eigen::Vector3d(9, 9, 9), 10.f, other)) {
      client_ptr->on_chunk(c, honest_origin);
      ++stranger_chunks;
    }
    auto forged = encode_submap(fake, Eigen::Vector3d(9, 9, 9), 10.f, req).at(0);
    forged.chunk_count = 0xFFFFFFFFu;
    client_ptr->on_chunk(forged, honest_origin);
    ++stranger_chunks;
    for (const auto& c : encode_submap(cloud, Eigen::Vector3d(0, 0, 0), 25.f, req)) client_ptr->on_chunk(c, honest_origin);
  };
  SubmapClient client("robot_1", publish, [&](const std::string& robot, const Origin& o) {
    return robot == "robot-2" && o.participant == honest_origin.participant;
  });
  client_ptr = &client;
  const auto got = client.request("robot-2", 42, 25.0, 2.0, 0);
  ASSERT_TRUE(got) << "the honest reply was not taken";
  EXPECT_EQ(got->size(), cloud.size());
  EXPECT_EQ(client.rejected_chunks(), static_cast<uint64_t>(stranger_chunks));
}

TEST(WireValidate, ChunksNamingAnotherResponderAreRefusedWithoutSpeaksFor) {
  using frame::daemon::SubmapClient;
  frame::Cloud cloud{{1.f, 2.f, 3.f}};
  SubmapClient* cp = nullptr;
  auto publish = [&](const SubmapRequest& req) {
    auto other = req;
    other.responder = "robot-9";
    for (const auto& c : encode_submap(cloud, Eigen::Vector3d(9, 9, 9), 10.f, other)) cp->on_chunk(c, Origin{"x"});
  };
  SubmapClient client("robot_1", publish);  // default: every origin believed
  cp = &client;
  EXPECT_FALSE(client.request("robot-2", 1, 10.0, 0.2, 0)) << "a reply from robot-9 answered a request to robot-2";
  EXPECT_EQ(client.rejected_chunks(), 1u);
}

// ---- the delivery thread survives throwing handlers -----------------------------------

namespace {

// b's on_submap_request throws std::bad_alloc for request 1, an int for 2, a
// std::runtime_error for 3, and records the others; a publishes 1..4 after a probe has
// gone through. Request 4 must arrive, with three faults counted.
void throwing_handlers_do_not_stop_delivery(const std::string& backend, int domain) {
  TransportConfig c;
  c.backend = backend;
  c.domain_id = domain;
  c.participant_name = "test_wire_validate";
  Collector ca;
  std::mutex m;
  std::condition_variable cv;
  std::vector<uint32_t> got;
  auto a = make_transport(c);
  auto b = make_transport(c);
  Handlers hb;
  hb.on_submap_request = [&](const SubmapRequest& r, const Origin&) {
    if (r.request_id == 1) throw std::bad_alloc();
    if (r.request_id == 2) throw 42;
    if (r.request_id == 3) throw std::runtime_error("defect in a handler");
    {
      std::lock_guard<std::mutex> l(m);
      got.push_back(r.request_id);
    }
    cv.notify_all();
  };
  b->start(hb);
  a->start(ca.handlers());
  // Reliable, volatile: wait until a probe gets through (the endpoints have matched).
  bool probed = false;
  for (int i = 0; i < 100 && !probed; ++i) {
    a->publish(sample_request("robot-a", 1000));
    std::unique_lock<std::mutex> l(m);
    probed = cv.wait_for(l, std::chrono::milliseconds(100), [&] { return !got.empty(); });
  }
  ASSERT_TRUE(probed) << backend << ": no delivery at all";
  for (uint32_t id : {1u, 2u, 3u, 4u}) a->publish(sample_request("robot-a", id));
  std::unique_lock<std::mutex> l(m);
  EXPECT_TRUE(cv.wait_for(l, std::chrono::seconds(10), [&] {
    return std::find(got.begin(), got.end(), 4u) != got.end();
  })) << backend << ": the message after the throwing handlers was not delivered";
  l.unlock();
  EXPECT_EQ(b->counters().handler_faults, 3u) << backend;
  EXPECT_EQ(b->counters().dropped, 0u) << backend;
  EXPECT_EQ(a->counters().handler_faults, 0u) << backend;
  a->stop();
  b->stop();
}

}  // namespace

TEST(WireValidate, ThrowingHandlerDoesNotStopDeliveryInproc) {
  throwing_handlers_do_not_stop_delivery("inproc", test_domain(100));
}
TEST(WireValidate, ThrowingHandlerDoesNotStopDeliveryFastdds) {
  throwing_handlers_do_not_stop_delivery("fastdds", test_domain(101));
}
TEST(WireValidate, ThrowingHandlerDoesNotStopDeliveryCyclone) {
  throwing_handlers_do_not_stop_delivery("cyclonedds", test_domain(102));
}

TEST(WireValidate, DispatcherQueueIsBounded) {
  Dispatcher d("test");
  d.start();
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  std::atomic<int> ran{0};
  ASSERT_TRUE(d.post("gate", 0, [gate] { gate.wait(); }));
  // Let the thread take the gate job, so that the queue itself is empty.
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  for (std::size_t i = 0; i < kMaxQueuedJobs; ++i) ASSERT_TRUE(d.post("job", 1, [&ran] { ++ran; })) << i;
  EXPECT_FALSE(d.post("one too many", 1, [&ran] { ++ran; }));
  EXPECT_EQ(d.dropped(), 1u);
  release.set_value();
  for (int i = 0; i < 200 && ran.load() < static_cast<int>(kMaxQueuedJobs); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(ran.load(), static_cast<int>(kMaxQueuedJobs));
  // Bytes: one message larger than the whole budget is dropped, a normal one still goes.
  EXPECT_FALSE(d.post("huge", kMaxQueuedBytes + 1, [&ran] { ++ran; }));
  EXPECT_EQ(d.dropped(), 2u);
  EXPECT_TRUE(d.post("small", 100, [&ran] { ++ran; }));
  for (int i = 0; i < 200 && ran.load() < static_cast<int>(kMaxQueuedJobs) + 1; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(ran.load(), static_cast<int>(kMaxQueuedJobs) + 1);
  EXPECT_EQ(d.handler_faults(), 0u);
  d.stop();
}
