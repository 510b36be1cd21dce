// Bytes on the radio, and what they cost in accuracy: every sphere coding of
// transport/submap_codec.hpp, and the quantised descriptors of core/descriptor/quantize.hpp,
// in one run.
//
// Figures (printed before the timings, one line a candidate):
//  - balm merges (three two-robot splits, B's frame moved by a yaw and a translation): the
//    merge runs on the spheres as the requester would decode them (thinned as the daemon
//    thins, encoded, reassembled); bytes per merge = descriptors as broadcast + the sphere
//    replies; T_e / R_e against the reference; the whole peer map at 6 B a point for scale.
//  - KITTI 00 pairs: GICP from identity of the target scan against the source's 25 m sphere,
//    raw vs decoded; translation and rotation error against the survey-grade ground truth.
//  - descriptors: retrieval recall@1/@5 and the yaw from w, float vs quantised (balm).
// Timings: encode and decode of a balm 25 m refinement sphere per coding.
#include "core/descriptor/quantize.hpp"
#include "bench/stats.hpp"
#include "core/io/frame_indexed.hpp"
#include "core/io/sequence.hpp"
#include "core/pipeline/offline.hpp"
#include "core/registration/gicp.hpp"
#include "core/submap/voxel.hpp"
#include "daemon/sphere_server.hpp"
#include "sim/simulate.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/submap_codec.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace {

using namespace frame;
using bench::median;
using transport::SphereCoding;

const std::string kData = FRAME_DATA_DIR;

struct Candidate {
  std::string name;
  bool raw = false;  // the format before coding: int16 mm, 6 B a point, points as thinned
  SphereCoding coding = SphereCoding::morton_zstd;
  int steps_per_voxel = transport::kStepsPerVoxel;
  bool flat = false;  // every reply at 0.25 m, the refinement sphere too
  int zstd_level = transport::kZstdLevel;
};

const std::vector<Candidate>& candidates() {
  static const std::vector<Candidate> c = {
      {"raw_int16_flat", true, SphereCoding::bitpack, 0, true},
      {"morton_v/8_flat", false, SphereCoding::morton_zstd, 8, true},
      {"raw_int16", true, SphereCoding::bitpack, 0},
      {"bitpack_v/8", false, SphereCoding::bitpack, 8},
      {"quant_zstd_v/8", false, SphereCoding::quant_zstd, 8},
      {"delta_zstd_v/8", false, SphereCoding::delta_zstd, 8},
      {"morton_zstd_v/4", false, SphereCoding::morton_zstd, 4},
      {"morton_zstd_v/8", false, SphereCoding::morton_zstd, 8},
      {"morton_zstd_v/16", false, SphereCoding::morton_zstd, 16},
      {"morton_v/8_zstd19", false, SphereCoding::morton_zstd, 8, false, 19},
  };
  return c;
}

transport::SubmapRequest request() {
  transport::SubmapRequest r;
  r.requester = "robot_1";
  r.responder = "robot_2";
  r.request_id = 1;
  return r;
}

// What one reply costs and what the requester gets back.
struct Reply {
  Cloud points;
  std::size_t bytes = 0;
};

Reply send(const Candidate& c, const Cloud& points, const Eigen::Vector3d& centre, float radius, double voxel) {
  Reply out;
  if (c.raw) {
    // The pre-coding wire format: 6 B a point in chunks of kMaxChunkPoints.
    for (std::size_t done = 0; done < std::max<std::size_t>(points.size(), 1); done += transport::kMaxChunkPoints) {
      transport::SubmapChunk k;
      k.requester = "robot_1", k.responder = "robot_2";
      k.xyz.resize(3 * std::min<std::size_t>(transport::kMaxChunkPoints, points.size() - done));
      out.bytes += transport::wire_bytes(k);
      if (points.empty()) break;
    }
    out.points = points;
    return out;
  }
  transport::SubmapCoding coding;
  coding.voxel_m = voxel;
  coding.coding = c.coding;
  coding.steps_per_voxel = c.steps_per_voxel;
  coding.zstd_level = c.zstd_level;
  const auto chunks = transport::encode_submap(points, centre, radius, request(), transport::kMaxChunkPoints, coding);
  transport::SubmapReassembler re(1);
  for (const auto& k : chunks) {
    out.bytes += transport::wire_bytes(k);
    re.add(k);
  }
  out.points = re.points();
  return out;
}

// ---- balm merges --------------------------------------------------------------------

struct Split {
  size_t first_b;
  RobotMap a, b;
  Pose truth;  // T_A_B
};

const std::vector<Split>& splits() {
  static const std::vector<Split> s = [] {
    std::vector<Split> out;
    if (!std::filesystem::exists(kData + "/balm/poses.txt")) return out;
    const auto backend = make_descriptor_backend({});
    const Sequence seq = open_sequence(kData + "/balm");
    Pose X = Pose::Identity();
    X.linear() = Rz(2.1);
    X.translation() = Eigen::Vector3d(40.0, -25.0, 1.0);
    for (size_t first_b : {115, 100, 130}) {
      Split sp;
      sp.first_b = first_b;
      BuildOptions a, b;
      a.last = first_b, a.reframe = leveled_frame(seq.poses[0]).inverse();
      b.first = first_b, b.reframe = leveled_frame(seq.poses[first_b]).inverse();
      sp.a = build_robot_map(seq, *backend, a);
      sp.b = transform_robot_map(build_robot_map(seq, *backend, b), X);
      sp.truth = a.reframe * (X * b.reframe).inverse();
      out.push_back(std::move(sp));
    }
    return out;
  }();
  return s;
}

// Descriptor bytes in batches of 10: with the float layout before (keyframe, double 3x4
// pose, float q and w: 1268 B a keyframe) and as broadcast now (transport::descriptor_wire_bytes:
// float pose from the batch origin, q packed; w goes with the spheres, counted there).
std::pair<std::size_t, std::size_t> descriptor_bytes(const std::vector<KeyframeDescriptor>& kfs) {
  const std::size_t now = transport::descriptor_wire_bytes(kfs, 10);
  if (kfs.empty()) return {0, now};
  const std::size_t per_kf_now = (transport::descriptor_wire_bytes(std::vector<KeyframeDescriptor>(10, kfs[0]), 10) -
                                  transport::descriptor_wire_bytes(std::vector<KeyframeDescriptor>(1, kfs[0]), 10)) / 9;
  const std::size_t per_kf_float = 4 + 4 + 12 * 8 + 4 + 4 * kfs[0].d.q.size() + 4 + 4 * kfs[0].d.w.size();
  return {now + kfs.size() * (per_kf_float - per_kf_now), now};
}

void balm_merges() {
  if (splits().empty()) {
    std::printf("[ figures ] balm: ../shared/data/balm not found, skipped\n");
    return;
  }
  const auto backend = make_descriptor_backend({});
  const MergeConfig config;
  // The daemon's reply policy: 0.1 m map, 0.25 m replies, 0.5 m for the refinement sphere;
  // "r_only" thins every reply to 0.25 m (the policy before the refinement sphere's voxel).
  const daemon::SphereServerParams server = daemon::reply_params(config);
  daemon::SphereServerParams flat = server;
  flat.wide_radius_m = 1e9;
  for (const Split& sp : splits()) {
    const auto [desc_now, desc_packed] = descriptor_bytes(sp.b.keyframes);
    std::printf("[ figures ] balm split B from %zu: %zu + %zu keyframes, peer map %zu points = %.0f KiB at 6 B; "
                "descriptors %zu B (%.0f B a keyframe) float, %zu B (%.0f B a keyframe) on the wire\n",
                sp.first_b, sp.a.keyframes.size(), sp.b.keyframes.size(), sp.b.map.size(), sp.b.map.size() * 6 / 1024.0,
                desc_now, static_cast<double>(desc_now) / sp.b.keyframes.size(), desc_packed,
                static_cast<double>(desc_packed) / sp.b.keyframes.size());
    std::vector<int> position(sp.b.keyframes.back().keyframe + 1, -1);
    for (size_t i = 0; i < sp.b.keyframes.size(); ++i) position[sp.b.keyframes[i].keyframe] = static_cast<int>(i);
    // Today's `frame merge` count: every raw 0.1 m sphere point at 6 B.
    {
      const MergeOutcome m = merge_robot_maps(sp.a, sp.b, *backend, config);
      std::printf("[ figures ]   %-18s spheres %7.1f KiB  merge %6.1f KiB  %-9s T_e %.3f m R_e %.3f deg  (frame merge's count before)\n",
                  "unthinned_6B", m.submap_bytes / 1024.0, (m.submap_bytes + desc_now) / 1024.0, to_string(m.status),
                  translation_error(sp.truth, m.T_own_peer), rotation_error_deg(sp.truth, m.T_own_peer));
    }
    for (const Candidate& c : candidates()) {
      std::size_t bytes = 0, points = 0, spheres = 0;
      const SphereRequest req = [&](int keyframe, double r) -> std::optional<Cloud> {
        if (keyframe < 0 || keyframe >= static_cast<int>(position.size()) || position[keyframe] < 0) return std::nullopt;
        const Eigen::Vector3d centre = sp.b.keyframes[position[keyframe]].T_map_sensor.translation();
        const daemon::ThinnedSphere t = daemon::thin_reply(sp.b.map.sphere(centre, r), r, c.flat ? flat : server);
        Reply rep = send(c, t.points, centre, static_cast<float>(r), t.voxel_m);
        bytes += rep.bytes;
        points += t.points.size();
        ++spheres;
        return std::move(rep.points);
      };
      // The peer's keyframes as a daemon receives them (pose and q through the wire, w packed
      // with each sphere), except for the raw candidate (the float layout before).
      const std::vector<KeyframeDescriptor> received = c.raw ? sp.b.keyframes : transport::as_received(sp.b.keyframes);
      const PeerWRequest w_of = [&](int keyframe) -> std::optional<std::vector<float>> {
        if (keyframe < 0 || keyframe >= static_cast<int>(position.size()) || position[keyframe] < 0) return std::nullopt;
        return transport::w_as_received(sp.b.keyframes[position[keyframe]].d.w);
      };
      const MergeOutcome m = merge_maps(sp.a, received, req, *backend, config, w_of);
      const std::size_t desc = c.raw ? desc_now : desc_packed;
      std::printf("[ figures ]   %-18s spheres %7.1f KiB  merge %6.1f KiB  %-9s T_e %.3f m R_e %.3f deg  "
                  "(%zu spheres, %zu points, %.2f B a point; peer map / merge %.1fx)\n",
                  c.name.c_str(), bytes / 1024.0, (bytes + desc) / 1024.0, to_string(m.status),
                  translation_error(sp.truth, m.T_own_peer), rotation_error_deg(sp.truth, m.T_own_peer), spheres, points,
                  points ? static_cast<double>(bytes) / points : 0.0, sp.b.map.size() * 6.0 / (bytes + desc));
    }
  }
}

// ---- KITTI pairs --------------------------------------------------------------------

void kitti_pairs() {
  if (!std::filesystem::exists(kData + "/kitti00/pairs.txt")) {
    std::printf("[ figures ] kitti00 not found, skipped\n");
    return;
  }
  const auto pairs = read_scan_pairs(kData + "/kitti00/pairs.txt");
  GicpConfig gc;  // as tests/test_registration_kitti.cpp
  gc.k_neighbors = 20;
  gc.max_correspondence_m = 1.0;
  gc.max_iterations = 64;
  constexpr double kVoxel = 0.25;
  constexpr float kRadius = 25.0f;
  auto path = [&](int f) { return indexed_scan_path(kData + "/kitti00/scans", f); };
  for (const Candidate& c : candidates()) {
    if (c.flat) continue;  // one 25 m sphere at 0.25 m: the policy does not apply
    std::vector<double> te, re;
    std::size_t bytes = 0, points = 0;
    for (const auto& p : pairs) {
      const Cloud target = voxel_downsample(load_cloud(path(p.target)), kVoxel);
      Cloud near;
      for (const auto& q : load_cloud(path(p.source)))
        if (q.norm() <= kRadius) near.push_back(q);
      const Cloud source = voxel_downsample(near, kVoxel);
      const Reply rep = send(c, source, Eigen::Vector3d::Zero(), kRadius, kVoxel);
      bytes += rep.bytes;
      points += source.size();
      const GicpResult g = align_gicp(target, rep.points, Pose::Identity(), gc);
      te.push_back(translation_error(p.T_target_source, g.T_target_source));
      re.push_back(rotation_error_deg(p.T_target_source, g.T_target_source));
    }
    std::printf("[ figures ] kitti %-18s %zu pairs: %.2f B a point (%zu points), T_e median %.2f cm max %.2f cm, "
                "R_e median %.3f max %.3f deg\n",
                c.name.c_str(), pairs.size(), static_cast<double>(bytes) / points, points, 100 * median(te),
                100 * *std::max_element(te.begin(), te.end()), median(re), *std::max_element(re.begin(), re.end()));
  }
}

// ---- descriptors --------------------------------------------------------------------

Descriptor packed(const Descriptor& d) {
  Descriptor out;
  out.q = unpack_q(pack_q(d.q)).values;
  out.w = unpack_w(pack_w(d.w)).values;
  return out;
}

// Recall@1/@5 of every query with a database place within near_m, and the yaw from w (float
// vs packed) over pairs < 2 m apart: one line for one data set.
void retrieval_figures(const char* name, const std::vector<Descriptor>& db, const std::vector<Eigen::Vector3d>& db_pos,
                       const std::vector<Descriptor>& query, const std::vector<Eigen::Vector3d>& query_pos, double near_m,
                       const DescriptorBackend& be) {
  auto recall = [&](bool use_packed, int& queries, int& h1, int& h5) {
    queries = h1 = h5 = 0;
    for (size_t b = 0; b < query.size(); ++b) {
      bool reachable = false;
      for (const auto& p : db_pos) reachable |= (p - query_pos[b]).norm() < near_m;
      if (!reachable) continue;
      ++queries;
      const Descriptor qb = use_packed ? packed(query[b]) : query[b];
      std::vector<std::pair<float, size_t>> ranked;
      for (size_t a = 0; a < db.size(); ++a) {
        const Descriptor da = use_packed ? packed(db[a]) : db[a];
        float d2 = 0;
        for (size_t i = 0; i < da.q.size(); ++i) d2 += (da.q[i] - qb.q[i]) * (da.q[i] - qb.q[i]);
        ranked.emplace_back(d2, a);
      }
      std::sort(ranked.begin(), ranked.end());
      for (size_t r = 0; r < std::min<size_t>(5, ranked.size()); ++r)
        if ((db_pos[ranked[r].second] - query_pos[b]).norm() < near_m) {
          h1 += r == 0;
          ++h5;
          break;
        }
    }
  };
  int n = 0, f1 = 0, f5 = 0, q1 = 0, q5 = 0;
  recall(false, n, f1, f5);
  recall(true, n, q1, q5);
  std::vector<double> shift;
  for (size_t i = 0; i < db.size(); ++i)
    for (size_t j = 0; j < query.size(); ++j)
      if ((db_pos[i] - query_pos[j]).norm() < 2.0) {
        const double yf = be.estimate_yaw(db[i], query[j]).yaw_rad;
        const double yq = be.estimate_yaw(packed(db[i]), packed(query[j])).yaw_rad;
        shift.push_back(std::abs(std::remainder(yq - yf, 2 * M_PI)) * 180 / M_PI);
      }
  if (n == 0 || shift.empty()) return;
  std::printf("[ figures ] descriptors %s (%d queries): recall@1 float %.3f packed %.3f, recall@5 float %.3f "
              "packed %.3f; yaw from packed w - float w over %zu pairs < 2 m: median %.3f max %.3f deg; "
              "q %zu -> %zu B, w %zu -> %zu B\n",
              name, n, static_cast<double>(f1) / n, static_cast<double>(q1) / n, static_cast<double>(f5) / n,
              static_cast<double>(q5) / n, shift.size(), median(shift), *std::max_element(shift.begin(), shift.end()),
              4 * db[0].q.size(), packed_bytes(db[0].q.size()), 4 * db[0].w.size(), packed_bytes(db[0].w.size()));
}

void descriptors() {
  const auto be = make_descriptor_backend({});
  if (std::filesystem::exists(kData + "/balm/poses.txt")) {
    const Sequence seq = open_sequence(kData + "/balm");
    std::vector<Descriptor> f[2];
    std::vector<Eigen::Vector3d> pos[2];
    for (size_t k = 0; k < seq.size(); ++k) {
      f[k >= 115].push_back(be->compute(load_scan(seq, k), seq.poses[k], {}));
      pos[k >= 115].push_back(seq.poses[k].translation());
    }
    retrieval_figures("balm B->A", f[0], pos[0], f[1], pos[1], 5.0, *be);
  }
  // Two simulated robots sharing 40% of their path, vlp16 and os1-64 (world-frame positions).
  sim::SimConfig c = sim::scenario_config("overlap", 21, 80);
  c.sensors = {"vlp16", "os1-64"};
  const sim::SimOutput s = sim::simulate(c);
  std::vector<Descriptor> f[2];
  std::vector<Eigen::Vector3d> pos[2];
  for (size_t r = 0; r < 2; ++r) {
    const sim::SimRobot& robot = s.robots[r];
    const SensorInfo sensor = robot.lidar.sensor_info();
    for (size_t k = 0; k < robot.scans.size(); ++k) {
      f[r].push_back(be->compute(robot.scans[k].points, robot.poses_gt[k], sensor));
      pos[r].push_back(robot.T_world_sensor(k).translation());
    }
  }
  retrieval_figures("sim overlap 2->1", f[0], pos[0], f[1], pos[1], 3.0, *be);
}

// ---- timings ------------------------------------------------------------------------

struct Sphere25 {
  Cloud points;
  Eigen::Vector3d centre;
  double voxel = 0.25;
};

const Sphere25& sphere25() {
  static const Sphere25 s = [] {
    Sphere25 out;
    if (splits().empty()) return out;
    const RobotMap& b = splits().front().b;
    out.centre = b.keyframes[b.keyframes.size() / 2].T_map_sensor.translation();
    daemon::SphereServerParams server;
    server.wide_radius_m = 30.0;  // timed at 0.25 m: the larger case
    const auto t = daemon::thin_reply(b.map.sphere(out.centre, 25.0), 25.0, server);
    out.points = t.points;
    out.voxel = t.voxel_m;
    return out;
  }();
  return s;
}

void BM_Encode(benchmark::State& state) {
  const Candidate& c = candidates()[static_cast<size_t>(state.range(0))];
  const Sphere25& s = sphere25();
  if (s.points.empty()) return state.SkipWithError("../shared/data/balm not found: skipping");
  transport::SubmapCoding coding;
  coding.voxel_m = s.voxel, coding.coding = c.coding, coding.steps_per_voxel = c.steps_per_voxel;
  coding.zstd_level = c.zstd_level;
  std::size_t bytes = 0;
  for (auto _ : state) {
    const auto chunks = transport::encode_submap(s.points, s.centre, 25.0f, request(), transport::kMaxChunkPoints, coding);
    bytes = 0;
    for (const auto& k : chunks) bytes += transport::wire_bytes(k);
    benchmark::DoNotOptimize(bytes);
  }
  state.SetLabel(c.name);
  state.counters["points"] = static_cast<double>(s.points.size());
  state.counters["KiB"] = bytes / 1024.0;
}

void BM_Decode(benchmark::State& state) {
  const Candidate& c = candidates()[static_cast<size_t>(state.range(0))];
  const Sphere25& s = sphere25();
  if (s.points.empty()) return state.SkipWithError("../shared/data/balm not found: skipping");
  transport::SubmapCoding coding;
  coding.voxel_m = s.voxel, coding.coding = c.coding, coding.steps_per_voxel = c.steps_per_voxel;
  const auto chunks = transport::encode_submap(s.points, s.centre, 25.0f, request(), transport::kMaxChunkPoints, coding);
  for (auto _ : state) {
    transport::SubmapReassembler re(1);
    for (const auto& k : chunks) re.add(k);
    benchmark::DoNotOptimize(re.points());
  }
  state.SetLabel(c.name);
}

// Candidates 0..2 are the raw format and the flat policy: only the coded ones are timed.
BENCHMARK(BM_Encode)->DenseRange(3, 9)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Decode)->DenseRange(3, 9)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  balm_merges();
  kitti_pairs();
  descriptors();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
