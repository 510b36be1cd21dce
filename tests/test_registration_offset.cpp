// Offset estimation: matched keyframes of two robots are metres apart, so T0 starts outside
// GICP's basin; estimate_offset must bring it inside. Synthetic scenes (no data needed) and
// the real balm sequence split into two robots (../shared/data/balm).
#include "core/io/sequence.hpp"
#include "core/registration/basin.hpp"
#include "core/registration/coarse.hpp"
#include "core/registration/gicp.hpp"
#include "core/submap/voxel.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <random>
#include <unordered_set>

namespace {

using frame::Cloud;
using frame::Pose;

constexpr double kSphereR = 10.0;
constexpr double kSphereVoxel = 0.25;
constexpr double kTolT = 0.10;
constexpr double kTolRDeg = 0.5;

Cloud transformed(const Cloud& c, const Pose& T) {
  Cloud out;
  out.reserve(c.size());
  for (const auto& p : c) out.push_back((T * p.cast<double>()).cast<float>());
  return out;
}

Pose yaw_pose(double yaw_deg, const Eigen::Vector3d& t) {
  Pose T = Pose::Identity();
  T.linear() = frame::Rz(yaw_deg * M_PI / 180.0);
  T.translation() = t;
  return T;
}

// T0 as the pipeline builds it: the descriptor's yaw (here the true rotation turned by a
// yaw error) and a translation that puts the source keyframe onto the target keyframe.
Pose keyframe_T0(const Pose& truth, double yaw_error_deg, const Eigen::Vector3d& target_kf,
                 const Eigen::Vector3d& source_kf) {
  Pose T0 = Pose::Identity();
  T0.linear() = frame::Rz(yaw_error_deg * M_PI / 180.0) * truth.linear();
  T0.translation() = target_kf - T0.linear() * source_kf;
  return T0;
}

struct Outcome {
  double coarse_t = 0, coarse_r = 0, t = 0, r = 0, alone_t = 0, alone_r = 0, score = 0, ms = 0;
  double ref_t = 0, ref_r = 0;  // coarse + GICP against GICP started at the truth
  double alone_ref_t = 0, alone_ref_r = 0;  // GICP alone against the same
  double truth_ref_t = 0, truth_ref_r = 0;  // GICP started at the truth, against the truth
};

// Offset estimation then GICP, and GICP alone from the same T0. target_center: the target
// keyframe, the centre of the target sphere (the pipeline knows it).
Outcome register_spheres(const Cloud& target, const Cloud& source, const Pose& T0, const Pose& truth,
                         const Eigen::Vector3d& target_center) {
  const frame::CoarseConfig cc;
  const frame::GicpConfig gc;
  Outcome o;
  frame::SphereRegion sphere;
  sphere.center = target_center;
  sphere.r = kSphereR;
  const auto start = std::chrono::steady_clock::now();
  const frame::CoarseResult c = frame::estimate_offset(target, source, T0, cc, sphere);
  o.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  o.score = c.score;
  o.coarse_t = frame::translation_error(truth, c.T_target_source);
  o.coarse_r = frame::rotation_error_deg(truth, c.T_target_source);
  const frame::GicpCloudPtr t = frame::prepare_gicp_cloud(target, gc);
  const frame::GicpCloudPtr s = frame::prepare_gicp_cloud(source, gc);
  const frame::GicpResult g = frame::align_gicp(*t, *s, c.T_target_source, gc);
  o.t = frame::translation_error(truth, g.T_target_source);
  o.r = frame::rotation_error_deg(truth, g.T_target_source);
  const frame::GicpResult alone = frame::align_gicp(*t, *s, T0, gc);
  const frame::GicpResult ref = frame::align_gicp(*t, *s, truth, gc);
  o.ref_t = frame::translation_error(ref.T_target_source, g.T_target_source);
  o.ref_r = frame::rotation_error_deg(ref.T_target_source, g.T_target_source);
  o.alone_ref_t = frame::translation_error(ref.T_target_source, alone.T_target_source);
  o.alone_ref_r = frame::rotation_error_deg(ref.T_target_source, alone.T_target_source);
  o.truth_ref_t = frame::translation_error(truth, ref.T_target_source);
  o.truth_ref_r = frame::rotation_error_deg(truth, ref.T_target_source);
  o.alone_t = frame::translation_error(truth, alone.T_target_source);
  o.alone_r = frame::rotation_error_deg(truth, alone.T_target_source);
  return o;
}

bool within(double t, double r) { return t <= kTolT && r <= kTolRDeg; }

// ---------------------------------------------------------------------------------------
// Synthetic: an L-shaped hall with pillars and crates, sampled densely, no data needed.

void add_patch(Cloud& out, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, std::mt19937& rng) {
  const Eigen::Vector3f e = hi - lo;
  float area = 1.0f;
  for (int a = 0; a < 3; ++a)
    if (e[a] > 0) area *= e[a];
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  for (int i = 0; i < static_cast<int>(area * 100.0f); ++i)
    out.push_back(lo + Eigen::Vector3f(u(rng), u(rng), u(rng)).cwiseProduct(e) +
                  Eigen::Vector3f(noise(rng), noise(rng), noise(rng)));
}

void add_box(Cloud& out, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, std::mt19937& rng,
             bool floor_and_ceiling) {
  using V = Eigen::Vector3f;
  if (floor_and_ceiling) {
    add_patch(out, lo, V(hi.x(), hi.y(), lo.z()), rng);
    add_patch(out, V(lo.x(), lo.y(), hi.z()), hi, rng);
  }
  add_patch(out, lo, V(hi.x(), lo.y(), hi.z()), rng);
  add_patch(out, V(lo.x(), hi.y(), lo.z()), hi, rng);
  add_patch(out, lo, V(lo.x(), hi.y(), hi.z()), rng);
  add_patch(out, V(hi.x(), lo.y(), lo.z()), hi, rng);
}

Cloud hall(unsigned seed) {
  std::mt19937 rng(seed);
  Cloud c;
  add_box(c, {-15, -10, 0}, {15, 10, 4}, rng, true);
  std::mt19937 layout(7);  // the same furniture in every sampling
  std::uniform_real_distribution<float> x(-13, 12), y(-8, 7), s(0.4f, 2.5f), h(0.5f, 4.0f);
  for (int i = 0; i < 14; ++i) {
    const Eigen::Vector3f lo(x(layout), y(layout), 0.0f);
    add_box(c, lo, lo + Eigen::Vector3f(s(layout), s(layout), h(layout)), rng, false);
  }
  return c;
}

TEST(RegistrationOffset, SyntheticHallFromMetresOff) {
  // Two samplings of the same hall, one map each; spheres around two keyframes 3-5 m apart.
  frame::VoxelMap map_a(0.1), map_b(0.1);
  map_a.insert(hall(1));
  map_b.insert(hall(2));
  const Pose G = yaw_pose(33.0, {7.0, -4.0, 0.5});  // B's frame: p_B = G p_world
  const Pose truth = G.inverse();                    // T_A_B
  const std::vector<std::pair<Eigen::Vector3d, Eigen::Vector3d>> keyframes = {
      {{-4, -2, 1.5}, {-1, 1, 1.2}}, {{5, 3, 1.5}, {1, 0, 1.6}}, {{0, 0, 1.5}, {3.5, -2.5, 1.5}}};
  int i = 0;
  for (const auto& [kf_a, kf_b] : keyframes) {
    const Cloud target = frame::voxel_downsample(map_a.sphere(kf_a, kSphereR), kSphereVoxel);
    const Cloud source = transformed(frame::voxel_downsample(map_b.sphere(kf_b, kSphereR), kSphereVoxel), G);
    const double yaw_err = (i++ % 2 == 0) ? 2.0 : -2.0;
    const Pose T0 = keyframe_T0(truth, yaw_err, kf_a, G * kf_b);
    const Outcome o = register_spheres(target, source, T0, truth, kf_a);
    std::printf("synthetic kf dist %.2f m: T0 off %.2f m; coarse %.3f m %.2f deg score %.2f (%.1f ms); "
                "+gicp %.3f m %.3f deg; gicp alone %.3f m %.2f deg\n",
                (kf_a - kf_b).norm(), frame::translation_error(truth, T0), o.coarse_t, o.coarse_r,
                o.score, o.ms, o.t, o.r, o.alone_t, o.alone_r);
    EXPECT_LT(o.coarse_t, 0.5);
    EXPECT_LT(o.coarse_r, 1.5);
    EXPECT_TRUE(within(o.t, o.r)) << o.t << " m " << o.r << " deg";
    EXPECT_GT(o.score, 0.5);
  }
}

// Keyframes 4-6 m apart: T0 is that far off, and the descriptor's yaw there is often 10-20
// deg off too (w is centred on a keyframe; seen from a point metres away the walls sit at
// other bearings). The offset search must take the yaw error out itself (a +-6 deg search
// ends 2-5 m and 3-7 deg off on these pairs), and the merge's chain, offset search ->
// coarse-voxel GICP (basin.hpp) -> GICP, must land on the place.
TEST(RegistrationOffset, SyntheticHallFourToSixMetresAndYawOff) {
  frame::VoxelMap map_a(0.1), map_b(0.1);
  map_a.insert(hall(4));
  map_b.insert(hall(5));
  const Pose G = yaw_pose(-124.0, {-18.0, 31.0, -0.7});  // B's frame: p_B = G p_world
  const Pose truth = G.inverse();
  struct Pair { Eigen::Vector3d a, b; double yaw_err_deg; };
  const std::vector<Pair> pairs = {{{-6, -3, 1.5}, {-2, 0.5, 1.4}, 12.0},   // 5.3 m
                                   {{6, -5, 1.5}, {2, -2, 1.6}, -14.0},      // 5.0 m
                                   {{0, -4, 1.5}, {5.5, -3, 1.5}, 8.0},     // 5.6 m
                                   {{-8, 4, 1.5}, {-4, 7, 1.5}, -11.0}};    // 5.0 m
  const frame::CoarseConfig cc;
  const frame::GicpConfig gc;
  for (const Pair& p : pairs) {
    const double dist = (p.a - p.b).norm();
    ASSERT_GE(dist, 4.0);
    ASSERT_LE(dist, 6.0);
    const Cloud target = frame::voxel_downsample(map_a.sphere(p.a, kSphereR), kSphereVoxel);
    const Cloud source = transformed(frame::voxel_downsample(map_b.sphere(p.b, kSphereR), kSphereVoxel), G);
    const Pose T0 = keyframe_T0(truth, p.yaw_err_deg, p.a, G * p.b);
    const frame::CoarseResult c = frame::estimate_offset(target, source, T0, cc, frame::SphereRegion{p.a, kSphereR});
    const Pose basin = frame::BasinAlign(target, source, gc)(c.T_target_source);
    const frame::GicpResult g = frame::align_gicp(target, source, basin, gc);
    const double t = frame::translation_error(truth, g.T_target_source);
    const double r = frame::rotation_error_deg(truth, g.T_target_source);
    std::printf("synthetic kf dist %.2f m, yaw off %.0f deg: T0 off %.2f m; coarse %.3f m %.2f deg; +basin +gicp "
                "%.3f m %.3f deg\n", dist, p.yaw_err_deg, frame::translation_error(truth, T0),
                frame::translation_error(truth, c.T_target_source), frame::rotation_error_deg(truth, c.T_target_source),
                t, r);
    EXPECT_GT(frame::translation_error(truth, T0), 3.0);  // the start is outside GICP's basin
    EXPECT_LT(frame::translation_error(truth, c.T_target_source), 0.5);
    EXPECT_LT(frame::rotation_error_deg(truth, c.T_target_source), 1.5);
    EXPECT_TRUE(within(t, r)) << t << " m " << r << " deg";
  }
}

// The merge prepares a sphere's basin side once (prepare_basin_cloud) and fits every
// candidate of that sphere against it: the fit must be the one BasinAlign computes from the
// clouds, whichever source comes first and however often the prepared target is reused.
TEST(RegistrationOffset, PreparedBasinCloudsFitAsFreshOnes) {
  frame::VoxelMap map_a(0.1), map_b(0.1);
  map_a.insert(hall(4));
  map_b.insert(hall(5));
  const Pose G = yaw_pose(-124.0, {-18.0, 31.0, -0.7});
  const Pose truth = G.inverse();
  const frame::GicpConfig gc;
  const Eigen::Vector3d at(-6, -3, 1.5);
  const Cloud target = frame::voxel_downsample(map_a.sphere(at, kSphereR), kSphereVoxel);
  const frame::GicpCloudPtr prepared_target = frame::prepare_basin_cloud(target, gc);
  ASSERT_GT(frame::gicp_cloud_size(*prepared_target), 50u);  // enough points for the basin fit to run
  // Two sources (two candidates at one own keyframe), each fitted twice from starts 1-2 m off.
  for (const Eigen::Vector3d& b : {Eigen::Vector3d(-2, 0.5, 1.4), Eigen::Vector3d(-7, -1, 1.5)}) {
    const Cloud source = transformed(frame::voxel_downsample(map_b.sphere(b, kSphereR), kSphereVoxel), G);
    const frame::GicpCloudPtr prepared_source = frame::prepare_basin_cloud(source, gc);
    const frame::BasinAlign fresh(target, source, gc);
    const frame::BasinAlign reused(*prepared_target, *prepared_source, gc);
    for (const Eigen::Vector3d& off : {Eigen::Vector3d(1.0, -0.5, 0.1), Eigen::Vector3d(-1.2, 1.0, 0.0)}) {
      Pose start = truth;
      start.translation() += off;
      const Pose a = fresh(start), r = reused(start);
      EXPECT_TRUE(a.matrix() == r.matrix()) << "fresh\n" << a.matrix() << "\nreused\n" << r.matrix();
      EXPECT_LT(frame::translation_error(truth, r), frame::translation_error(truth, start));  // it did fit
    }
  }
}

bool same_result(const frame::CoarseResult& a, const frame::CoarseResult& b) {
  return a.T_target_source.matrix() == b.T_target_source.matrix() && a.score == b.score &&
         a.second_score == b.second_score && a.hypotheses == b.hypotheses;
}

// The merge keeps one CoarseTarget per own sphere and searches every yaw peak of every
// candidate on that keyframe against it: each search must return exactly what a search
// against the cloud alone returns, whether its grids were kept from an earlier source or
// (a source placed far off, whose crop drops target points) built for it.
TEST(RegistrationOffset, APreparedTargetSearchesExactlyAsTheCloudAlone) {
  frame::VoxelMap map_a(0.1), map_b(0.1);
  map_a.insert(hall(4));
  map_b.insert(hall(5));
  const Pose G = yaw_pose(-124.0, {-18.0, 31.0, -0.7});
  const Pose truth = G.inverse();
  const frame::CoarseConfig cc;
  const Eigen::Vector3d at(-6, -3, 1.5);
  const frame::SphereRegion sphere{at, kSphereR};
  const Cloud target = frame::voxel_downsample(map_a.sphere(at, kSphereR), kSphereVoxel);
  frame::CoarseTarget prepared = frame::prepare_coarse_target(target, cc, sphere);
  struct Start { Eigen::Vector3d b; double yaw_err_deg; Eigen::Vector3d off; };
  const std::vector<Start> starts = {{{-2, 0.5, 1.4}, 12.0, {0, 0, 0}},
                                     {{-2, 0.5, 1.4}, -6.0, {0, 0, 0}},
                                     {{-7, -1, 1.5}, 8.0, {0, 0, 0}},
                                     {{-7, -1, 1.5}, 8.0, {30.0, 0, 0}}};  // crop drops target points
  int reused = 0;
  for (const Start& st : starts) {
    const Cloud source = transformed(frame::voxel_downsample(map_b.sphere(st.b, kSphereR), kSphereVoxel), G);
    Pose T0 = keyframe_T0(truth, st.yaw_err_deg, at, G * st.b);
    T0.translation() += st.off;
    const frame::CoarseResult fresh = frame::estimate_offset(target, source, T0, cc, sphere);
    const frame::CoarseResult kept = frame::estimate_offset(prepared, source, T0);
    EXPECT_TRUE(same_result(fresh, kept)) << "fresh " << fresh.score << " " << fresh.second_score << "\n"
                                          << fresh.T_target_source.matrix() << "\nkept " << kept.score << " "
                                          << kept.second_score << "\n" << kept.T_target_source.matrix();
    EXPECT_EQ(fresh.grids_reused, 0);
    if (st.off.norm() > 0) {  // it searched, on its own cropped grids
      EXPECT_GT(kept.hypotheses, 0);
      EXPECT_EQ(kept.grids_reused, 0);
    }
    reused += kept.grids_reused;
  }
  EXPECT_EQ(reused, 2 * 2);  // both levels' grids, kept for the second and third searches
  ASSERT_EQ(prepared.grids.size(), 2u);

  // The comparison sees a kept grid that is not the fresh one: the same cells half a voxel
  // off.
  const Cloud source = transformed(frame::voxel_downsample(map_b.sphere(starts[0].b, kSphereR), kSphereVoxel), G);
  const Pose T0 = keyframe_T0(truth, starts[0].yaw_err_deg, at, G * starts[0].b);
  const frame::CoarseResult fresh = frame::estimate_offset(target, source, T0, cc, sphere);
  for (frame::CoarseTarget::Level& l : prepared.grids) l.grid.origin.x() += 0.5f * l.voxel;
  const frame::CoarseResult shifted = frame::estimate_offset(prepared, source, T0);
  EXPECT_EQ(shifted.grids_reused, 2);
  EXPECT_FALSE(same_result(fresh, shifted));
}

TEST(RegistrationOffset, EmptyInputsReturnTheInitialGuess) {
  const Pose T0 = yaw_pose(10, {1, 2, 3});
  const frame::CoarseConfig cc;
  const frame::CoarseResult a = frame::estimate_offset(Cloud{}, hall(3), T0, cc);
  EXPECT_EQ(a.score, 0.0);
  EXPECT_LT(frame::translation_error(T0, a.T_target_source), 1e-12);
  const frame::CoarseResult b = frame::estimate_offset(hall(3), Cloud{}, T0, cc);
  EXPECT_EQ(b.score, 0.0);
}

// ---------------------------------------------------------------------------------------
// Real data: balm, robot A = scans 0-114, robot B = scans 115-176 (the data README).

struct Balm {
  std::vector<Pose> poses;
  frame::VoxelMap a{0.1}, b{0.1};
};

const Balm& balm() {
  static Balm* data = [] {
    auto* d = new Balm;
    const frame::Sequence seq = frame::open_sequence(frame::test::data_path("balm"));
    d->poses = seq.poses;
    for (size_t k = 0; k < seq.size(); ++k)
      (k <= 114 ? d->a : d->b).insert(frame::load_scan(seq, k), seq.poses[k]);
    return d;
  }();
  return *data;
}

// Fraction of the source sphere's 0.5 m voxels also occupied in the target sphere.
double overlap(const Cloud& target, const Cloud& source) {
  const float inv = 2.0f;
  std::unordered_set<uint64_t> occupied;
  for (const auto& p : target) occupied.insert(frame::voxel_key(p, inv));
  size_t hit = 0;
  for (const auto& p : source) hit += occupied.count(frame::voxel_key(p, inv));
  return source.empty() ? 0.0 : static_cast<double>(hit) / source.size();
}

TEST(RegistrationOffset, BalmKeyframesMetresApart) {
  FRAME_REQUIRE_DATA("balm/poses.txt");
  const Balm& d = balm();
  const Pose G = yaw_pose(-71.0, {23.0, 9.0, -1.2});  // B's unknown frame: p_B = G p_world
  const Pose truth = G.inverse();

  // Pairs (A scan, B scan) 2-6 m apart that see the same place: one per B scan, every 6th
  // B scan, the A scan whose distance is closest to the next target distance of 2..6 m.
  const double wanted[] = {2.0, 3.0, 4.0, 5.0, 6.0, 2.5, 3.5, 4.5, 5.5};
  int n_pairs = 0, n_ok = 0, n_alone_ok = 0, w = 0;
  for (int j = 115; j <= 176 && n_pairs < 9; j += 6) {
    const Eigen::Vector3d pb = d.poses[j].translation();
    int best_i = -1;
    double best_gap = 1e9;
    for (int i = 0; i <= 114; ++i) {
      const double dist = (d.poses[i].translation() - pb).norm();
      if (dist < 2.0 || dist > 6.0) continue;
      if (std::abs(dist - wanted[w]) < best_gap) { best_gap = std::abs(dist - wanted[w]); best_i = i; }
    }
    if (best_i < 0) continue;
    const Eigen::Vector3d pa = d.poses[best_i].translation();
    const Cloud target = frame::voxel_downsample(d.a.sphere(pa, kSphereR), kSphereVoxel);
    const Cloud source_world = frame::voxel_downsample(d.b.sphere(pb, kSphereR), kSphereVoxel);
    const double ov = overlap(target, source_world);
    if (ov < 0.5) continue;  // not the same place
    const Cloud source = transformed(source_world, G);
    const double yaw_err = (n_pairs % 2 == 0) ? 2.0 : -2.0;
    const Pose T0 = keyframe_T0(truth, yaw_err, pa, G * pb);
    const Outcome o = register_spheres(target, source, T0, truth, pa);
    ++n_pairs;
    ++w;
    n_ok += within(o.ref_t, o.ref_r);
    n_alone_ok += within(o.alone_ref_t, o.alone_ref_r);
    std::printf("balm A%03d-B%03d: %5zu/%5zu pts, overlap %.2f, T0 off %.2f m %.1f deg; coarse %.3f m %.2f deg "
                "score %.2f (%.1f ms); +gicp %.3f m %.3f deg (vs reference %.3f m %.3f deg); gicp alone %.3f m %.2f deg (vs reference %.3f m); "
                "reference vs truth %.3f m %.3f deg\n",
                best_i, j, target.size(), source.size(), ov, frame::translation_error(truth, T0),
                frame::rotation_error_deg(truth, T0), o.coarse_t, o.coarse_r, o.score, o.ms, o.t, o.r,
                o.ref_t, o.ref_r, o.alone_t, o.alone_r, o.alone_ref_t, o.truth_ref_t, o.truth_ref_r);
    const std::string name = "A" + std::to_string(best_i) + "-B" + std::to_string(j);
    // The balm poses are odometry: the two robots' maps disagree with them by up to ~0.8 deg
    // (GICP started at the pose truth moves that far, at 0.1 m voxels too; with B's frame
    // origin ~25 m from the data that is up to ~0.6 m of translation_error). So the
    // 0.10 m / 0.5 deg check is against that reference alignment of the two maps (GICP from
    // the truth), and the pose truth only gets the rotation bound the data allows.
    EXPECT_TRUE(within(o.ref_t, o.ref_r)) << name << ": " << o.ref_t << " m " << o.ref_r << " deg from the reference";
    EXPECT_LE(o.r, 1.0) << name;
    RecordProperty("t_err_vs_truth_" + name, std::to_string(o.t));
    RecordProperty("t_err_vs_reference_" + name, std::to_string(o.ref_t));
    RecordProperty("gicp_alone_t_err_vs_reference_" + name, std::to_string(o.alone_ref_t));
  }
  RecordProperty("pairs", n_pairs);
  RecordProperty("coarse_gicp_within_tolerance_of_reference", n_ok);
  RecordProperty("gicp_alone_within_tolerance_of_reference", n_alone_ok);
  std::printf("balm: %d pairs; coarse+gicp within %.2f m / %.1f deg of the reference: %d; gicp alone: %d\n", n_pairs,
              kTolT, kTolRDeg, n_ok, n_alone_ok);
  EXPECT_GE(n_pairs, 5);
  // The point of the offset search: from metres off, GICP alone mostly fails.
  EXPECT_LT(n_alone_ok, n_pairs);
}

}  // namespace
