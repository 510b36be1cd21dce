// Quantised descriptors (core/descriptor/quantize.hpp): the decoder rejects every bad
// header before allocating, and place retrieval and the yaw from w are as good quantised as
// in float, on the real balm sequence and on simulated robots. Figures are printed.
#include "core/descriptor/quantize.hpp"

#include "core/descriptor/descriptor.hpp"
#include "core/io/sequence.hpp"
#include "sim/simulate.hpp"
#include "test_util.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

namespace frame {
namespace {

// Recall may drop by at most this much (balm: one query of 25; sim: 2 of ~50): 8 bits keep
// the q error at range / 510, a few percent of the distance between places.
constexpr double kRecallMargin = 0.04;
// The yaw from quantised w stays within a third of a yaw bin (3 deg at 120 sectors) of the
// float estimate for the same pair (the parabola through the peak moves, the peak does not);
// the merge's offset search covers far more. Measured: 0.13 deg balm, 0.51 deg sim.
constexpr double kYawShiftMaxDeg = 1.0;

Descriptor quantised(const Descriptor& d) {
  Descriptor out;
  out.q = unpack_q(pack_q(d.q), d.q.size()).values;
  out.w = unpack_w(pack_w(d.w), d.w.size()).values;
  return out;
}

float qdist(const std::vector<float>& a, const std::vector<float>& b) {
  float s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s);
}

double angle_deg(double a, double b) { return std::abs(std::remainder(a - b, 2 * M_PI)) * 180 / M_PI; }

double yaw_of(const Pose& T) {
  const Pose L = leveled_frame(T);
  return std::atan2(L.linear()(1, 0), L.linear()(0, 0));
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

struct Recall {
  int queries = 0, hit1 = 0, hit5 = 0;
  double r1() const { return queries ? static_cast<double>(hit1) / queries : 0.0; }
  double r5() const { return queries ? static_cast<double>(hit5) / queries : 0.0; }
};

// Every query with a database place within `near_m` ranks the database by q distance; a hit
// is a database place within near_m among the first 1 / 5.
Recall retrieval(const std::vector<Descriptor>& db, const std::vector<Eigen::Vector3d>& db_pos,
                 const std::vector<Descriptor>& query, const std::vector<Eigen::Vector3d>& query_pos, double near_m) {
  Recall r;
  for (size_t b = 0; b < query.size(); ++b) {
    bool reachable = false;
    for (const auto& p : db_pos) reachable |= (p - query_pos[b]).norm() < near_m;
    if (!reachable) continue;
    ++r.queries;
    std::vector<std::pair<float, size_t>> ranked;
    for (size_t a = 0; a < db.size(); ++a) ranked.emplace_back(qdist(query[b].q, db[a].q), a);
    std::sort(ranked.begin(), ranked.end());
    for (size_t k = 0; k < std::min<size_t>(5, ranked.size()); ++k)
      if ((db_pos[ranked[k].second] - query_pos[b]).norm() < near_m) {
        r.hit1 += k == 0;
        ++r.hit5;
        break;
      }
  }
  return r;
}

TEST(Quantize, RoundTripWithinHalfAStep) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> U(-2.0f, 4.0f);
  std::vector<float> v(64);
  for (auto& x : v) x = U(rng);
  const PackedQ p = pack_q(v);
  ASSERT_EQ(p.codes.size(), v.size());
  EXPECT_EQ(packed_bytes(v.size()), kPackedQBytes);
  const UnpackedVector u = unpack_q(p, 64);
  ASSERT_FALSE(u.error);
  const float lo = *std::min_element(v.begin(), v.end()), hi = *std::max_element(v.begin(), v.end());
  EXPECT_NEAR(p.step, (hi - lo) / 255.0f, 1e-6f);
  for (size_t i = 0; i < v.size(); ++i) EXPECT_LE(std::abs(u.values[i] - v[i]), 0.5f * p.step + 1e-5f) << i;
  // The extremes are exact (up to float rounding): the range is never clipped.
  EXPECT_NEAR(*std::min_element(u.values.begin(), u.values.end()), lo, 1e-5f);
  EXPECT_NEAR(*std::max_element(u.values.begin(), u.values.end()), hi, 1e-4f);
}

TEST(Quantize, ConstantAndNonFiniteInputs) {
  const PackedW c = pack_w(std::vector<float>(240, 0.25f));
  EXPECT_EQ(c.step, 0.0f);
  const UnpackedVector u = unpack_w(c, 240);
  ASSERT_FALSE(u.error);
  for (float x : u.values) EXPECT_EQ(x, 0.25f);
  // A NaN or an infinity becomes the minimum, never a code outside the range.
  std::vector<float> v = {0.5f, NAN, 1.0f, INFINITY, -INFINITY};
  const UnpackedVector n = unpack_q(pack_q(v));
  ASSERT_FALSE(n.error);
  EXPECT_FLOAT_EQ(n.values[1], 0.5f);
  EXPECT_FLOAT_EQ(n.values[3], 0.5f);
  EXPECT_FLOAT_EQ(n.values[2], 1.0f);
  EXPECT_TRUE(pack_q({}).codes.empty());
}

TEST(Quantize, DecoderRejectsBadHeaders) {
  PackedQ good = pack_q(std::vector<float>(64, 1.0f));
  good.step = 0.01f;
  ASSERT_FALSE(unpack_q(good, 64).error);
  auto expect = [](const UnpackedVector& u, UnpackCheck c) {
    ASSERT_TRUE(u.error);
    EXPECT_EQ(u.error->check, c) << to_string(u.error->check);
    EXPECT_TRUE(u.values.empty());
  };
  PackedQ p = good;
  p.codes.clear();
  expect(unpack_q(p), UnpackCheck::dims);
  p.codes.assign(kMaxPackedQDims + 1, 0);
  expect(unpack_q(p), UnpackCheck::dims);
  expect(unpack_q(good, 63), UnpackCheck::dims);  // not the backend's q_size
  for (float bad : {NAN, INFINITY, -INFINITY, 2 * kMaxPackedMagnitude}) {
    p = good, p.offset = bad;
    expect(unpack_q(p), UnpackCheck::offset);
  }
  for (float bad : {NAN, INFINITY, -1e-3f, kMaxPackedMagnitude / 100}) {
    p = good, p.step = bad;
    expect(unpack_q(p), UnpackCheck::step);
  }
  PackedW w = pack_w(std::vector<float>(240, 0.5f));
  w.codes.assign(kMaxPackedWDims + 1, 0);
  expect(unpack_w(w), UnpackCheck::dims);
}

// Balm, robot A = scans 0..114, robot B = 115..176 (data README): every B scan queries A's
// q; a hit is an A scan within 5 m. The yaw between scans < 2 m apart, from w.
TEST(QuantizeBalm, RetrievalAndYawUnchanged) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const Sequence seq = open_sequence(test::data_path("balm"));
  ASSERT_EQ(seq.size(), 177u);
  const auto be = make_descriptor_backend(DescriptorConfig{});
  std::vector<Descriptor> full, quant;
  std::vector<Eigen::Vector3d> pos;
  for (size_t k = 0; k < seq.size(); ++k) {
    full.push_back(be->compute(load_scan(seq, k), seq.poses[k], {}));
    quant.push_back(quantised(full.back()));
    pos.push_back(seq.poses[k].translation());
  }
  const size_t kB = 115;
  auto part = [](const auto& v, size_t a, size_t b) { return std::vector(v.begin() + a, v.begin() + b); };
  const Recall rf = retrieval(part(full, 0, kB), part(pos, 0, kB), part(full, kB, 177), part(pos, kB, 177), 5.0);
  const Recall rq = retrieval(part(quant, 0, kB), part(pos, 0, kB), part(quant, kB, 177), part(pos, kB, 177), 5.0);

  std::vector<double> err_f, err_q, shift;
  for (size_t i = 0; i < seq.size(); ++i)
    for (size_t j = 0; j < seq.size(); ++j) {
      if (i == j || (pos[i] - pos[j]).norm() > 2.0) continue;
      const double truth = yaw_of(seq.poses[j]) - yaw_of(seq.poses[i]);
      const double yf = be->estimate_yaw(full[i], full[j]).yaw_rad, yq = be->estimate_yaw(quant[i], quant[j]).yaw_rad;
      err_f.push_back(angle_deg(yf, truth));
      err_q.push_back(angle_deg(yq, truth));
      shift.push_back(angle_deg(yq, yf));
    }
  ASSERT_GT(shift.size(), 100u);
  const double max_shift = *std::max_element(shift.begin(), shift.end());
  std::printf("[ figures ] balm retrieval B->A (%d queries): recall@1 float %.3f quantised %.3f, recall@5 float %.3f "
              "quantised %.3f; yaw (%zu pairs < 2 m): error median float %.2f quantised %.2f deg, "
              "quantised - float max %.3f deg; q %zu B, w %zu B packed\n",
              rf.queries, rf.r1(), rq.r1(), rf.r5(), rq.r5(), shift.size(), median(err_f), median(err_q), max_shift,
              packed_bytes(full[0].q.size()), packed_bytes(full[0].w.size()));
  EXPECT_GE(rf.r1(), 0.84);  // tests/test_descriptor_balm.cpp's float figure
  EXPECT_GE(rq.r1(), rf.r1() - kRecallMargin);
  EXPECT_GE(rq.r5(), rf.r5() - kRecallMargin);
  EXPECT_LE(max_shift, kYawShiftMaxDeg);
  EXPECT_LE(median(err_q), median(err_f) + 0.1);
}

// Two simulated robots sharing 40% of their path (sim "overlap"), different sensors: robot
// 2's keyframes query robot 1's (a hit within 3 m, world frame); yaw against the truth.
TEST(QuantizeSim, RetrievalAndYawUnchanged) {
  sim::SimConfig c = sim::scenario_config("overlap", 21, 80);
  c.sensors = {"vlp16", "os1-64"};
  const sim::SimOutput s = sim::simulate(c);
  const auto be = make_descriptor_backend(DescriptorConfig{});
  std::vector<Descriptor> f[2], q[2];
  std::vector<Eigen::Vector3d> pos[2];
  std::vector<double> yaw[2];
  for (size_t r = 0; r < 2; ++r) {
    const sim::SimRobot& robot = s.robots[r];
    const SensorInfo sensor = robot.lidar.sensor_info();
    for (size_t k = 0; k < robot.scans.size(); ++k) {
      f[r].push_back(be->compute(robot.scans[k].points, robot.poses_gt[k], sensor));
      q[r].push_back(quantised(f[r].back()));
      const Pose Tw = robot.T_world_sensor(k);
      pos[r].push_back(Tw.translation());
      yaw[r].push_back(yaw_of(Tw));
    }
  }
  const Recall rf = retrieval(f[0], pos[0], f[1], pos[1], 3.0), rq = retrieval(q[0], pos[0], q[1], pos[1], 3.0);
  std::vector<double> err_f, err_q, shift;
  for (size_t i = 0; i < f[0].size(); ++i)
    for (size_t j = 0; j < f[1].size(); ++j) {
      if ((pos[0][i] - pos[1][j]).norm() > 2.0) continue;
      // Levelled own = Rz(yaw) * levelled peer: the yaw of peer's frame in own's.
      const double truth = yaw[1][j] - yaw[0][i];
      const double yf = be->estimate_yaw(f[0][i], f[1][j]).yaw_rad, yq = be->estimate_yaw(q[0][i], q[1][j]).yaw_rad;
      err_f.push_back(angle_deg(yf, truth));
      err_q.push_back(angle_deg(yq, truth));
      shift.push_back(angle_deg(yq, yf));
    }
  ASSERT_GT(rf.queries, 10);
  ASSERT_GT(shift.size(), 10u);
  const double max_shift = *std::max_element(shift.begin(), shift.end());
  std::printf("[ figures ] sim overlap retrieval 2->1 (%d queries): recall@1 float %.3f quantised %.3f, recall@5 "
              "float %.3f quantised %.3f; yaw (%zu pairs < 2 m): error median float %.2f quantised %.2f deg, "
              "quantised - float max %.3f deg\n",
              rf.queries, rf.r1(), rq.r1(), rf.r5(), rq.r5(), shift.size(), median(err_f), median(err_q), max_shift);
  EXPECT_GE(rf.r5(), 0.5);  // the float descriptor finds the shared stretch at all
  EXPECT_GE(rq.r1(), rf.r1() - kRecallMargin);
  EXPECT_GE(rq.r5(), rf.r5() - kRecallMargin);
  EXPECT_LE(max_shift, kYawShiftMaxDeg);
  EXPECT_LE(median(err_q), median(err_f) + 0.1);
}

}  // namespace
}  // namespace frame
