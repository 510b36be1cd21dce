// The fourier descriptor on the real balm sequence (handheld 64-beam, tilts up to 22 deg):
// rotation invariance, cross-sensor agreement, levelling, and two-robot retrieval.
// Figures are printed ([ figures ] lines) so that a run documents what was measured.
#include "core/candidates/candidates.hpp"
#include "core/descriptor/descriptor.hpp"
#include "core/index/place_index.hpp"
#include "core/io/sequence.hpp"
#include "core/scan/range_image.hpp"
#include "core/scan/sensor.hpp"
#include "test_util.hpp"

#include <algorithm>
#include <cstdio>
#include <random>
#include <string>

namespace frame {
namespace {

constexpr int kScans = 177;
constexpr int kFirstB = 115;  // robot A = 0..114, robot B = 115..176 (data README)

float qdist(const Descriptor& a, const Descriptor& b) {
  float s = 0;
  for (size_t i = 0; i < a.q.size(); ++i) s += (a.q[i] - b.q[i]) * (a.q[i] - b.q[i]);
  return std::sqrt(s);
}

double yaw_of(const Pose& T) {
  const Pose L = leveled_frame(T);
  return std::atan2(L.linear()(1, 0), L.linear()(0, 0));
}

double angle_error_deg(double a, double b) { return std::abs(std::remainder(a - b, 2 * M_PI)) * 180 / M_PI; }

double percentile(std::vector<double> v, double f) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(f * v.size()))];
}

// The whole sequence, loaded once for every test of the suite.
struct Balm {
  Sequence seq;
  std::vector<Cloud> scans;
  std::vector<Descriptor> full, thin15, thin10;
  float median_inter_place = 0;  // median q distance between scans > 10 m apart
};

class DescriptorBalm : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!test::have_data("balm/poses.txt")) return;
    data_ = new Balm;
    data_->seq = open_sequence(test::data_path("balm"));
    const auto be = make_descriptor_backend(DescriptorConfig{});
    for (size_t k = 0; k < data_->seq.size(); ++k) {
      data_->scans.push_back(load_scan(data_->seq, k));
      const Cloud& c = data_->scans.back();
      const Pose& T = data_->seq.poses[k];
      data_->full.push_back(be->compute(c, T, {}));
      data_->thin15.push_back(be->compute(thin_to_beams(c, 16, -15, 15), T, {}));
      data_->thin10.push_back(be->compute(thin_to_beams(c, 16, -10, 10), T, {}));
    }
    std::vector<double> d;
    for (size_t i = 0; i < data_->full.size(); ++i)
      for (size_t j = i + 1; j < data_->full.size(); ++j)
        if (distance(i, j) > 10.0) d.push_back(qdist(data_->full[i], data_->full[j]));
    data_->median_inter_place = static_cast<float>(percentile(d, 0.5));
  }
  static void TearDownTestSuite() {
    delete data_;
    data_ = nullptr;
  }
  void SetUp() override {
    FRAME_REQUIRE_DATA("balm/poses.txt");
    ASSERT_EQ(data_->seq.size(), static_cast<size_t>(kScans));
  }
  static double distance(size_t i, size_t j) {
    return (data_->seq.poses[i].translation() - data_->seq.poses[j].translation()).norm();
  }
  static Balm* data_;
  std::unique_ptr<DescriptorBackend> backend = make_descriptor_backend(DescriptorConfig{});
};
Balm* DescriptorBalm::data_ = nullptr;

// A real scan turned about the levelled z by random yaws: q moves by a small fraction of
// the inter-place distance, the yaw is found within 2 deg.
TEST_F(DescriptorBalm, RotationInvariance) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(-M_PI, M_PI);
  std::vector<double> fractions, yaw_errors;
  for (int k = 0; k < kScans; k += 6) {
    const Pose& T = data_->seq.poses[k];
    const Eigen::Matrix3f R = leveling_rotation(T);
    for (int t = 0; t < 3; ++t) {
      const double yaw = U(rng);
      // Turning the levelled scan by yaw, expressed in the sensor frame (pose unchanged).
      const Eigen::Matrix3f M = R.transpose() * Rz(yaw).cast<float>() * R;
      Cloud c = data_->scans[k];
      for (auto& p : c) p = M * p;
      const Descriptor d = backend->compute(c, T, {});
      fractions.push_back(qdist(d, data_->full[k]) / data_->median_inter_place);
      yaw_errors.push_back(angle_error_deg(backend->estimate_yaw(d, data_->full[k]).yaw_rad, yaw));
    }
  }
  std::printf("[ figures ] rotation: q shift / median inter-place q distance: median %.3f p90 %.3f max %.3f; "
              "yaw error deg: median %.2f max %.2f (%zu rotations, median inter-place %.4f)\n",
              percentile(fractions, 0.5), percentile(fractions, 0.9), percentile(fractions, 1.0),
              percentile(yaw_errors, 0.5), percentile(yaw_errors, 1.0), fractions.size(), data_->median_inter_place);
  // Measured: median 0.079, p90 0.163, max 0.266.
  EXPECT_LT(percentile(fractions, 0.5), 0.10);
  EXPECT_LT(percentile(fractions, 0.9), 0.20);
  EXPECT_LT(percentile(yaw_errors, 1.0), 2.0);
}

// 16 beams +-15 deg and +-10 deg simulated from the same scans (then turned by a random
// yaw): q stays nearer the full scan's q than the typical other place, yaw within 2 deg.
TEST_F(DescriptorBalm, CrossSensor) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-M_PI, M_PI);
  for (const auto& [vmax, set] : {std::pair{15.0, &data_->thin15}, std::pair{10.0, &data_->thin10}}) {
    std::vector<double> fractions, yaw_errors;
    for (int k = 0; k < kScans; ++k) fractions.push_back(qdist((*set)[k], data_->full[k]) / data_->median_inter_place);
    for (int k = 0; k < kScans; k += 4) {
      const Pose& T = data_->seq.poses[k];
      const Eigen::Matrix3f R = leveling_rotation(T);
      const double yaw = U(rng);
      const Eigen::Matrix3f M = R.transpose() * Rz(yaw).cast<float>() * R;
      Cloud c = thin_to_beams(data_->scans[k], 16, -vmax, vmax);
      for (auto& p : c) p = M * p;
      yaw_errors.push_back(angle_error_deg(backend->estimate_yaw(data_->full[k], backend->compute(c, T, {})).yaw_rad, -yaw));
    }
    const double within2 = static_cast<double>(std::count_if(yaw_errors.begin(), yaw_errors.end(), [](double e) { return e < 2.0; })) / yaw_errors.size();
    std::printf("[ figures ] cross-sensor 16 beams +-%.0f: q distance to full / median inter-place: median %.3f p90 %.3f; "
                "yaw error deg: median %.2f p90 %.2f, within 2 deg %.3f (%zu)\n",
                vmax, percentile(fractions, 0.5), percentile(fractions, 0.9), percentile(yaw_errors, 0.5),
                percentile(yaw_errors, 0.9), within2, yaw_errors.size());
    // Measured: median 0.16 / 0.18, p90 0.37 / 0.87; within 2 deg 0.96 / 0.82.
    EXPECT_LT(percentile(fractions, 0.5), 0.3) << vmax;
    EXPECT_LT(percentile(fractions, 0.9), 1.0) << vmax;
    EXPECT_LT(percentile(yaw_errors, 0.5), 1.0) << vmax;
    EXPECT_GT(within2, vmax > 12 ? 0.9 : 0.75) << vmax;
  }
}

// Pairs of nearby scans (< 2 m) with different tilts: the yaw between their levelled frames
// (the truth from the world poses) is found.
TEST_F(DescriptorBalm, LevellingAcrossTilts) {
  std::vector<double> errors;
  double max_tilt_diff = 0;
  for (int i = 0; i < kScans; ++i)
    for (int j = 0; j < kScans; ++j) {
      if (i == j || distance(i, j) > 2.0) continue;
      const Pose &Ti = data_->seq.poses[i], &Tj = data_->seq.poses[j];
      const double tilt_i = std::acos(std::clamp(Ti.linear()(2, 2), -1.0, 1.0)), tilt_j = std::acos(std::clamp(Tj.linear()(2, 2), -1.0, 1.0));
      if (std::abs(tilt_i - tilt_j) < 5 * M_PI / 180) continue;
      max_tilt_diff = std::max(max_tilt_diff, std::abs(tilt_i - tilt_j));
      const YawEstimate y = backend->estimate_yaw(data_->full[i], data_->full[j]);
      errors.push_back(angle_error_deg(y.yaw_rad, yaw_of(Tj) - yaw_of(Ti)));
    }
  ASSERT_GT(errors.size(), 20u);
  std::printf("[ figures ] tilt: %zu pairs < 2 m apart with tilts differing by 5..%.0f deg: yaw error deg median %.2f p75 %.2f p90 %.2f\n",
              errors.size(), max_tilt_diff * 180 / M_PI, percentile(errors, 0.5), percentile(errors, 0.75), percentile(errors, 0.9));
  // Measured: median 1.28, p75 2.55, p90 4.39 (the pairs are up to 2 m apart: parallax).
  EXPECT_LT(percentile(errors, 0.5), 2.0);
  EXPECT_LT(percentile(errors, 0.75), 3.5);
}

// Two robots: each B scan queries A's q (brute force). A hit is an A scan within 5 m.
TEST_F(DescriptorBalm, TwoRobotRetrieval) {
  for (const auto& [name, set] : {std::pair{"full", &data_->full}, std::pair{"16x15", &data_->thin15}, std::pair{"16x10", &data_->thin10}}) {
    int queries = 0, hit1 = 0, hit5 = 0;
    for (int b = kFirstB; b < kScans; ++b) {
      bool reachable = false;
      for (int a = 0; a < kFirstB; ++a) reachable |= distance(a, b) < 5.0;
      if (!reachable) continue;
      ++queries;
      std::vector<std::pair<float, int>> ranked;
      for (int a = 0; a < kFirstB; ++a) ranked.emplace_back(qdist((*set)[b], data_->full[a]), a);
      std::sort(ranked.begin(), ranked.end());
      for (int r = 0; r < 5; ++r)
        if (distance(ranked[r].second, b) < 5.0) {
          hit1 += r == 0;
          ++hit5;
          break;
        }
    }
    const double r1 = static_cast<double>(hit1) / queries, r5 = static_cast<double>(hit5) / queries;
    std::printf("[ figures ] retrieval B(%s) -> A(full): %d queries, recall@1 %.3f recall@5 %.3f\n", name, queries, r1, r5);
    // Measured: recall@1 0.92 / 0.88 / 0.76, recall@5 0.96 / 0.96 / 0.92. Before floor and
    // ceiling returns were dropped (core/descriptor/fourier.cpp) the +-10 deg peer had 0.88
    // at recall@1 (3 of 25 queries more); that change is what lets an aerial robot match
    // ground robots (tests/test_merge_sim.cpp), and the 16-beam balm merges went 19 -> 20/20.
    const bool narrow = std::string(name) == "16x10";
    EXPECT_GE(r1, narrow ? 0.76 : 0.84) << name;
    EXPECT_GE(r5, 0.92) << name;
  }
}

// Two-robot splits at random seams (both roles, own or peer thinned to 16 beams +-15 deg):
// the candidates the merge refines (core/candidates, default config) hold pairs of
// keyframes of one place (within 5 m), and in most splits two of them independent (>= 5 m
// apart in both maps): verification wants a second opinion before it merges. The
// retrieval half of the scoreboard's balm groups (bench/bench_retrieval measures it on the
// scoreboard's own splits).
TEST_F(DescriptorBalm, CandidatesHoldTheRightPlace) {
  std::mt19937 rng(20261215);
  std::uniform_int_distribution<int> seam_d(30, kScans - 30), coin(0, 1);
  // floor2: two independent right pairs. Measured 0.200 / 0.933 / 0.933 (with 3 own
  // neighbours a query, before: 0.167 / 0.933 / 0.567); a right pair in 30/30 each.
  struct Kind { const char* name; bool own16, peer16; double floor2; };
  CandidateConfig three;  // the config before: 3 own neighbours a query
  three.neighbors_per_query = 3;
  for (const Kind kind : {Kind{"same", false, false, 0.2}, Kind{"own16", true, false, 0.9},
                          Kind{"peer16", false, true, 0.9}}) {
    int splits = 0, found = 0, twice = 0, twice3 = 0;
    for (int t = 0; t < 30; ++t) {
      const int seam = seam_d(rng);
      const bool a_is_own = coin(rng) == 1;
      std::vector<KeyframeDescriptor> own, peer;
      for (int k = 0; k < kScans; ++k) {
        const bool is_own = (k < seam) == a_is_own;
        const bool thin = is_own ? kind.own16 : kind.peer16;
        (is_own ? own : peer).push_back({k, data_->seq.poses[k], thin ? data_->thin15[k] : data_->full[k]});
      }
      bool reachable = false;
      for (const auto& o : own)
        for (const auto& p : peer) reachable |= distance(o.keyframe, p.keyframe) < 5.0;
      if (!reachable) continue;
      ++splits;
      const PlaceIndex index(own);
      // Right pairs among the candidates, and whether two of them are independent.
      auto right_places = [&](const CandidateConfig& config) {
        std::vector<Candidate> right;
        for (const Candidate& c : find_candidates(index, own, peer, config))
          if (distance(own[c.own].keyframe, peer[c.peer].keyframe) < 5.0) right.push_back(c);
        int independent = right.empty() ? 0 : 1;
        for (size_t i = 1; i < right.size() && independent < 2; ++i)
          if (distance(own[right[i].own].keyframe, own[right[0].own].keyframe) >= 5.0 &&
              distance(peer[right[i].peer].keyframe, peer[right[0].peer].keyframe) >= 5.0)
            independent = 2;
        return independent;
      };
      const int now = right_places(CandidateConfig{});
      found += now >= 1;
      twice += now >= 2;
      twice3 += right_places(three) >= 2;
    }
    const double rate = static_cast<double>(found) / splits, rate2 = static_cast<double>(twice) / splits;
    std::printf("[ figures ] candidates (%s), %d splits: a right place pair among them %.3f, two independent ones %.3f "
                "(with 3 neighbours a query: %.3f)\n", kind.name, splits, rate, rate2,
                static_cast<double>(twice3) / splits);
    EXPECT_GE(rate, 0.96) << kind.name;
    EXPECT_GE(rate2, kind.floor2) << kind.name;
  }
}

}  // namespace
}  // namespace frame
