// GICP on synthetic scenes (no data needed): a known transform is recovered, and
// min_eigenvalue tells a straight corridor (axis unconstrained) from a room.
#include "core/registration/covariance.hpp"
#include "core/registration/gicp.hpp"
#include "core/registration/grid_knn.hpp"
#include "core/registration/kdtree.hpp"
#include "core/registration/se3.hpp"
#include "core/submap/voxel.hpp"

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include <algorithm>
#include <iostream>
#include <limits>
#include <random>
#include <string>
#include <thread>

namespace {

using frame::Cloud;
using frame::Pose;

// Points sampled uniformly on an axis-aligned rectangle [lo, hi] (one extent zero), 1 cm noise.
void add_patch(Cloud& out, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, float per_m2,
               std::mt19937& rng) {
  const Eigen::Vector3f e = hi - lo;
  float area = 1.0f;
  for (int a = 0; a < 3; ++a)
    if (e[a] > 0) area *= e[a];
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  const int n = static_cast<int>(area * per_m2);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3f p = lo + Eigen::Vector3f(u(rng), u(rng), u(rng)).cwiseProduct(e);
    out.push_back(p + Eigen::Vector3f(noise(rng), noise(rng), noise(rng)));
  }
}

// Floor, ceiling and the four walls of a box, plus the faces of a few pillars.
void add_box_faces(Cloud& out, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, float per_m2,
                   std::mt19937& rng, bool floor_and_ceiling = true) {
  using V = Eigen::Vector3f;
  if (floor_and_ceiling) {
    add_patch(out, lo, V(hi.x(), hi.y(), lo.z()), per_m2, rng);
    add_patch(out, V(lo.x(), lo.y(), hi.z()), hi, per_m2, rng);
  }
  add_patch(out, lo, V(hi.x(), lo.y(), hi.z()), per_m2, rng);
  add_patch(out, V(lo.x(), hi.y(), lo.z()), hi, per_m2, rng);
  add_patch(out, lo, V(lo.x(), hi.y(), hi.z()), per_m2, rng);
  add_patch(out, V(hi.x(), lo.y(), lo.z()), hi, per_m2, rng);
}

Cloud room(unsigned seed) {
  std::mt19937 rng(seed);
  Cloud c;
  add_box_faces(c, {-6, -4, 0}, {6, 4, 3}, 150, rng);
  add_box_faces(c, {-3, -1, 0}, {-2.4f, -0.4f, 3}, 300, rng, false);
  add_box_faces(c, {2, 1, 0}, {3.5f, 1.5f, 1.2f}, 300, rng, false);
  return frame::voxel_downsample(c, 0.2);
}

// A straight corridor along x: floor, ceiling and two side walls, open at both ends.
Cloud corridor(unsigned seed) {
  std::mt19937 rng(seed);
  Cloud c;
  add_patch(c, {-20, -1.5f, 0}, {20, 1.5f, 0}, 150, rng);
  add_patch(c, {-20, -1.5f, 3}, {20, 1.5f, 3}, 150, rng);
  add_patch(c, {-20, -1.5f, 0}, {20, -1.5f, 3}, 150, rng);
  add_patch(c, {-20, 1.5f, 0}, {20, 1.5f, 3}, 150, rng);
  return frame::voxel_downsample(c, 0.2);
}

Cloud transformed(const Cloud& c, const Pose& T) {
  Cloud out;
  out.reserve(c.size());
  for (const auto& p : c) out.push_back((T * p.cast<double>()).cast<float>());
  return out;
}

Pose make_pose(double roll_deg, double pitch_deg, double yaw_deg, const Eigen::Vector3d& t) {
  const double d = M_PI / 180.0;
  Pose T = Pose::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw_deg * d, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(pitch_deg * d, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll_deg * d, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = t;
  return T;
}

TEST(RegistrationGicp, Se3ExpIsARigidMotion) {
  frame::Vector6d xi;
  xi << 0.1, -0.2, 0.3, 1.0, 2.0, -0.5;
  const Pose T = frame::se3_exp(xi);
  EXPECT_NEAR((T.linear() * T.linear().transpose() - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(Eigen::AngleAxisd(T.linear()).angle(), xi.head<3>().norm(), 1e-12);
  // A pure translation twist is that translation.
  xi.head<3>().setZero();
  EXPECT_NEAR((frame::se3_exp(xi).translation() - xi.tail<3>()).norm(), 0.0, 1e-12);
}

TEST(RegistrationGicp, PlaneCovarianceHasEpsAlongTheNormal) {
  Cloud plane;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) plane.emplace_back(0.1f * i, 0.1f * j, 0.0f);
  std::vector<uint32_t> idx(plane.size());
  for (uint32_t i = 0; i < idx.size(); ++i) idx[i] = i;
  const Eigen::Matrix3f C = frame::regularized_covariance(plane, idx.data(), idx.size(), 1e-3);
  EXPECT_NEAR(C(2, 2), 1e-3, 1e-6);
  EXPECT_NEAR(C(0, 0), 1.0, 1e-5);
  EXPECT_NEAR(C(1, 1), 1.0, 1e-5);
  // Too few neighbours: no shape, identity.
  EXPECT_TRUE(frame::regularized_covariance(plane, idx.data(), 3, 1e-3).isIdentity());
}

// A neighbourhood's covariance (sums of its six distinct entries) is the regularisation of
// the dense centred sum of outer products, bit for bit, at map coordinates of hundreds of
// metres, for neighbourhoods of 5 to 40 points.
TEST(RegistrationGicp, NeighbourhoodCovarianceIsTheDenseOneBitForBit) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  for (int trial = 0; trial < 500; ++trial) {
    const size_t n = 5 + static_cast<size_t>(trial) % 36;
    const Eigen::Vector3f centre(300.0f + 10.0f * u(rng), -200.0f + 10.0f * u(rng), 5.0f * u(rng));
    Cloud points;
    for (size_t i = 0; i < n; ++i) points.push_back(centre + Eigen::Vector3f(u(rng), u(rng), 0.02f * u(rng)));
    std::vector<uint32_t> idx(n);
    for (uint32_t i = 0; i < n; ++i) idx[i] = n - 1 - i;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const uint32_t i : idx) mean += points[i].cast<double>();
    mean /= static_cast<double>(n);
    Eigen::Matrix3d dense = Eigen::Matrix3d::Zero();
    for (const uint32_t i : idx) {
      const Eigen::Vector3d d = points[i].cast<double>() - mean;
      dense.noalias() += d * d.transpose();
    }
    dense /= static_cast<double>(n);
    const Eigen::Matrix3f expected = frame::regularize(dense, 1e-3);
    const Eigen::Matrix3f got = frame::regularized_covariance(points, idx.data(), n, 1e-3);
    for (int e = 0; e < 9; ++e) ASSERT_EQ(got.data()[e], expected.data()[e]) << "trial " << trial << " entry " << e;
  }
}

// A symmetric positive semi-definite matrix U diag(values) U^T with a random rotation U.
Eigen::Matrix3d random_covariance(const Eigen::Vector3d& values, std::mt19937& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  const Eigen::Matrix3d U = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().toRotationMatrix();
  return U * values.asDiagonal() * U.transpose();
}

// The closed-form regularisation (the smallest eigenvector alone) against the full
// eigen-decomposition, on covariances with distinct eigenvalues: planes (a small normal
// eigenvalue), planes whose two in-plane eigenvalues are equal (the closed form's
// ill-conditioned end, acos(-1)), elongated and generic shapes, at scales from millimetre
// to hundred-metre neighbourhoods.
TEST(RegistrationGicp, ClosedFormRegularisationMatchesTheEigenDecomposition) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const double scale = std::pow(10.0, -6.0 + 10.0 * u(rng));
    Eigen::Vector3d values;
    switch (i % 4) {
      case 0: values << 1e-4 * u(rng), 0.5 + u(rng), 0.5 + u(rng); break;  // a plane
      case 1: values << 1e-6 * u(rng), 1.0, 1.0; break;                     // a round plane
      case 2: values << 0.1 * u(rng), 0.2 + 0.1 * u(rng), 5.0 + u(rng); break;
      default: values << u(rng), 1.0 + u(rng), 2.0 + u(rng); break;
    }
    const Eigen::Matrix3d C = random_covariance(scale * values, rng);
    const Eigen::Matrix3f fast = frame::regularize(C, 1e-3);
    const Eigen::Matrix3f plain = frame::regularize_by_eigendecomposition(C, 1e-3);
    worst = std::max(worst, static_cast<double>((fast - plain).cwiseAbs().maxCoeff()));
    ASSERT_LT((fast - plain).cwiseAbs().maxCoeff(), 1e-5f) << "case " << i << " values " << values.transpose();
    // The normal is an eigenvector of the smallest eigenvalue.
    const Eigen::Vector3d n = frame::smallest_eigenvector(C);
    ASSERT_NEAR(n.norm(), 1.0, 1e-12);
    ASSERT_LT((C * n - scale * values(0) * n).norm(), 1e-9 * scale) << "case " << i;
  }
  std::cout << "largest coefficient difference " << worst << "\n";
}

// Where the smallest eigenvalue is repeated the normal is any vector of its eigenspace, in
// both computations: the result must still have eigenvalues (eps, 1, 1) and its eps
// direction must lie in that eigenspace. Collinear and duplicate points (from
// regularized_covariance), lines, and exact multiples of the identity.
TEST(RegistrationGicp, ClosedFormRegularisationOfDegenerateCovariances) {
  auto expect_regularised_along_smallest = [](const Eigen::Matrix3d& C, const char* what) {
    const Eigen::Matrix3f R = frame::regularize(C, 1e-3);
    ASSERT_TRUE(R.allFinite()) << what;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> er(R);
    EXPECT_NEAR(er.eigenvalues()(0), 1e-3f, 1e-6f) << what;
    EXPECT_NEAR(er.eigenvalues()(1), 1.0f, 1e-6f) << what;
    EXPECT_NEAR(er.eigenvalues()(2), 1.0f, 1e-6f) << what;
    const Eigen::Vector3d n = er.eigenvectors().col(0).cast<double>();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> ec(C);
    const double spread = std::max(ec.eigenvalues()(2), 1e-300);
    // n^T C n is the smallest eigenvalue for a vector of its eigenspace.
    EXPECT_LT(n.dot(C * n) - ec.eigenvalues()(0), 1e-6 * spread) << what;
  };
  std::mt19937 rng(3);
  for (int i = 0; i < 200; ++i) {
    expect_regularised_along_smallest(random_covariance(Eigen::Vector3d(0.0, 0.0, 1.0), rng), "line");
    expect_regularised_along_smallest(random_covariance(Eigen::Vector3d(1e-7, 1e-7, 2.0), rng), "thick line");
    expect_regularised_along_smallest(random_covariance(Eigen::Vector3d(0.0, 1.0, 1.0), rng), "flat round plane");
  }
  Cloud line, dup;
  for (int i = 0; i < 20; ++i) line.emplace_back(300.0f + 0.05f * i, -200.0f + 0.02f * i, 10.0f + 0.01f * i);
  for (int i = 0; i < 20; ++i) dup.emplace_back(312.5f, -201.25f, 7.0f);
  std::vector<uint32_t> idx(20);
  for (uint32_t i = 0; i < idx.size(); ++i) idx[i] = i;
  const Eigen::Matrix3f from_line = frame::regularized_covariance(line, idx.data(), idx.size(), 1e-3);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> el(from_line);
  EXPECT_NEAR(el.eigenvalues()(0), 1e-3f, 1e-6f);
  EXPECT_NEAR(el.eigenvalues()(2), 1.0f, 1e-6f);
  // The line's direction is in the plane of the patch, not its normal.
  const Eigen::Vector3f along = (line.back() - line.front()).normalized();
  EXPECT_NEAR(along.dot(from_line * along), 1.0f, 1e-4f);
  // Duplicate points and an isotropic covariance: no direction is special; both computations
  // give the same (eps along x).
  const Eigen::Matrix3f from_dup = frame::regularized_covariance(dup, idx.data(), idx.size(), 1e-3);
  EXPECT_TRUE(from_dup.allFinite());
  EXPECT_TRUE(from_dup.isApprox(frame::regularize_by_eigendecomposition(Eigen::Matrix3d::Zero(), 1e-3)));
  EXPECT_TRUE(frame::regularize(Eigen::Matrix3d::Identity() * 0.3, 1e-3)
                  .isApprox(frame::regularize_by_eigendecomposition(Eigen::Matrix3d::Identity() * 0.3, 1e-3)));
  EXPECT_TRUE(frame::regularize(Eigen::Matrix3d::Zero(), 1e-3).isApprox(frame::regularize_by_eigendecomposition(Eigen::Matrix3d::Zero(), 1e-3)));
  Eigen::Matrix3d nan = Eigen::Matrix3d::Identity();
  nan(0, 1) = nan(1, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(frame::regularize(nan, 1e-3).allFinite());
}

// The grid's order of the points (by cell key, then index) from counting sorts equals a
// comparison sort's, for clouds within the counting sort's cell range and beyond it.
TEST(RegistrationGicp, GridCellOrderIsTheSortedOrder) {
  std::mt19937 rng(9);
  for (const int64_t span : {int64_t{3}, int64_t{40}, int64_t{1} << 18}) {
    std::uniform_int_distribution<int64_t> c(1, span);
    const size_t n = 5000;
    std::vector<std::array<int64_t, 3>> coord(n);
    std::vector<uint64_t> key(n);
    for (size_t i = 0; i < n; ++i) {
      coord[i] = {c(rng), c(rng), c(rng)};
      key[i] = frame::grid_knn_detail::pack(coord[i][0], coord[i][1], coord[i][2]);
    }
    std::vector<std::pair<uint64_t, uint32_t>> sorted(n);
    for (size_t i = 0; i < n; ++i) sorted[i] = {key[i], static_cast<uint32_t>(i)};
    std::sort(sorted.begin(), sorted.end());
    const std::vector<uint32_t> order = frame::grid_knn_detail::order_by_cell(coord, key);
    ASSERT_EQ(order.size(), n);
    for (size_t s = 0; s < n; ++s) ASSERT_EQ(order[s], sorted[s].second) << "span " << span << " rank " << s;
  }
}

TEST(RegistrationGicp, RecoversAKnownTransformInARoom) {
  const Cloud target = room(1);
  const Pose truth = make_pose(1.0, -2.0, 6.0, {0.5, -0.3, 0.1});
  // The source is another sampling of the same room, seen from T^-1: p_target = T p_source.
  const Cloud source = transformed(room(2), truth.inverse());
  const frame::GicpConfig config;
  const frame::GicpResult r = frame::align_gicp(target, source, Pose::Identity(), config);
  EXPECT_TRUE(r.converged);
  EXPECT_LT(frame::translation_error(truth, r.T_target_source), 0.01);
  EXPECT_LT(frame::rotation_error_deg(truth, r.T_target_source), 0.1);
  EXPECT_GT(r.inlier_ratio, 0.95);
  EXPECT_LT(r.rmse_m, 0.1);
  EXPECT_NEAR(r.fitness, r.rmse_m * r.rmse_m, 1e-12);
  EXPECT_EQ(r.inliers, static_cast<size_t>(std::lround(r.inlier_ratio * source.size())));
  // H is symmetric positive definite in a room.
  EXPECT_NEAR((r.H - r.H.transpose()).norm(), 0.0, 1e-6 * r.H.norm());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<frame::Matrix6d>(r.H).eigenvalues()(0), 0.0);
}

TEST(RegistrationGicp, PreparedCloudsAreReusable) {
  const Cloud target = room(3);
  const frame::GicpConfig config;
  const frame::GicpCloudPtr t = frame::prepare_gicp_cloud(target, config);
  EXPECT_EQ(frame::gicp_cloud_size(*t), target.size());
  for (double yaw : {-4.0, 3.0}) {
    const Pose truth = make_pose(0.0, 0.0, yaw, {-0.3, 0.4, 0.0});
    const frame::GicpCloudPtr s = frame::prepare_gicp_cloud(transformed(room(4), truth.inverse()), config);
    const frame::GicpResult r = frame::align_gicp(*t, *s, Pose::Identity(), config);
    EXPECT_LT(frame::translation_error(truth, r.T_target_source), 0.01) << "yaw " << yaw;
    EXPECT_LT(frame::rotation_error_deg(truth, r.T_target_source), 0.1) << "yaw " << yaw;
  }
}

// The normal equations are summed chunk by chunk in chunk order, whichever thread took a
// chunk: the same iterations, transform and H to the last bit with 1, 2 and 3 threads (and
// with the two clouds prepared side by side or one after the other).
TEST(RegistrationGicp, SameResultForEveryThreadCount) {
  const Pose truth = make_pose(1.0, -2.0, 6.0, {0.5, -0.3, 0.1});
  const Cloud target = room(25), source = transformed(room(26), truth.inverse());
  frame::GicpConfig config;
  config.threads = 1;
  const frame::GicpResult one = frame::align_gicp(target, source, Pose::Identity(), config);
  EXPECT_LT(frame::translation_error(truth, one.T_target_source), 0.01);
  for (const int threads : {2, 3, 4}) {
    config.threads = threads;
    const frame::GicpResult r = frame::align_gicp(target, source, Pose::Identity(), config);
    EXPECT_EQ(r.iterations, one.iterations) << threads << " threads";
    EXPECT_EQ(r.inliers, one.inliers) << threads << " threads";
    EXPECT_TRUE(r.T_target_source.matrix() == one.T_target_source.matrix()) << threads << " threads";
    EXPECT_TRUE(r.H == one.H) << threads << " threads";
  }
}

// Two fits of one problem are the same fit: the same iterations, convergence, inliers,
// transform, H and RMSE, to the last bit.
void expect_same_fit(const frame::GicpResult& a, const frame::GicpResult& b, const std::string& what) {
  EXPECT_GT(a.iterations, 2) << what;
  EXPECT_EQ(a.iterations, b.iterations) << what;
  EXPECT_EQ(a.converged, b.converged) << what;
  EXPECT_EQ(a.inliers, b.inliers) << what;
  EXPECT_TRUE(a.T_target_source.matrix() == b.T_target_source.matrix()) << what;
  EXPECT_TRUE(a.H == b.H) << what;
  EXPECT_EQ(a.rmse_m, b.rmse_m) << what;
}

// Keeping a correspondence while the point moved less than half the gap to the second
// nearest target point gives the correspondences a search gives: the same iterations, the
// same transform and H to the last bit, from near and far starts, in a room and in a
// corridor (where the fit slides along the axis), with the merge's settings and the bench's.
TEST(RegistrationGicp, ReusedCorrespondencesChangeNothing) {
  const Pose truth = make_pose(1.0, -2.0, 6.0, {0.5, -0.3, 0.1});
  const std::vector<std::pair<Cloud, Cloud>> scenes = {{room(21), transformed(room(22), truth.inverse())},
                                                       {corridor(23), transformed(corridor(24), truth.inverse())}};
  for (size_t sc = 0; sc < scenes.size(); ++sc)
    for (const Pose& start : {Pose::Identity(), make_pose(0.0, 0.0, 3.0, {0.8, 0.4, -0.1})})
      for (const double eps_m : {1e-4, 1e-3}) {
        frame::GicpConfig on;
        on.translation_eps_m = eps_m;
        on.rotation_eps_rad = eps_m / 10.0;
        frame::GicpConfig off = on;
        off.reuse_correspondences = false;
        const frame::GicpResult a = frame::align_gicp(scenes[sc].first, scenes[sc].second, start, on);
        const frame::GicpResult b = frame::align_gicp(scenes[sc].first, scenes[sc].second, start, off);
        const std::string what = "scene " + std::to_string(sc) + " eps " + std::to_string(eps_m);
        expect_same_fit(a, b, what);
        const size_t n = scenes[sc].second.size();  // without reuse every pass searches every point
        EXPECT_EQ(b.searches % n, 0u) << what;
        EXPECT_GE(b.searches, static_cast<size_t>(b.iterations) * n) << what;
        EXPECT_LT(a.searches * 10, b.searches * 9) << what;  // the late iterations mostly keep theirs
        std::cout << what << ": " << a.iterations << " iterations, " << a.searches << " searches instead of "
                  << b.searches << "\n";
      }
}

// A thread keeps a fit's per-point state (correspondences, search positions, keep radii,
// M') for its next fit: a fit after others on the same thread is the fit a fresh thread
// makes, to the last bit and with as many searches. Before it: a fit with a larger source,
// and a one-step fit of the same source against another target that ends where the next
// fit starts (its last search positions are the next fit's first, and its keep radii would
// hold there).
TEST(RegistrationGicp, AFitDoesNotDependOnTheFitsBeforeItOnItsThread) {
  const Pose truth = make_pose(1.0, -2.0, 6.0, {0.5, -0.3, 0.1});
  const Cloud room_t = room(51), other_room_t = room(55), room_s = transformed(room(52), truth.inverse());
  const Cloud corridor_t = corridor(53), corridor_s = transformed(corridor(54), truth.inverse());
  ASSERT_GT(corridor_s.size(), room_s.size());
  frame::GicpConfig config;
  config.threads = 1;  // every fit on the calling thread
  frame::GicpConfig one_step = config;
  one_step.max_iterations = 1;
  const Pose start = make_pose(0.0, 0.0, 3.0, {0.8, 0.4, -0.1});
  Pose stepped;
  std::thread([&] { stepped = frame::align_gicp(other_room_t, room_s, start, one_step).T_target_source; }).join();
  ASSERT_FALSE(stepped.matrix() == start.matrix());
  frame::GicpResult fresh_room, fresh_stepped, fresh_corridor;
  std::thread([&] { fresh_room = frame::align_gicp(room_t, room_s, start, config); }).join();
  std::thread([&] { fresh_stepped = frame::align_gicp(room_t, room_s, stepped, config); }).join();
  std::thread([&] { fresh_corridor = frame::align_gicp(corridor_t, corridor_s, start, config); }).join();
  frame::GicpResult room_after, stepped_after, corridor_after;
  std::thread([&] {
    frame::align_gicp(corridor_t, corridor_s, Pose::Identity(), config);
    room_after = frame::align_gicp(room_t, room_s, start, config);
    frame::align_gicp(other_room_t, room_s, start, one_step);
    stepped_after = frame::align_gicp(room_t, room_s, stepped, config);
    corridor_after = frame::align_gicp(corridor_t, corridor_s, start, config);
  }).join();
  expect_same_fit(fresh_room, room_after, "room after a corridor");
  expect_same_fit(fresh_stepped, stepped_after, "room after a step against another room");
  expect_same_fit(fresh_corridor, corridor_after, "corridor after rooms");
  EXPECT_EQ(room_after.searches, fresh_room.searches);
  EXPECT_EQ(stepped_after.searches, fresh_stepped.searches);
  EXPECT_EQ(corridor_after.searches, fresh_corridor.searches);
}

// A correspondence searched among the k nearest neighbours of the point's last
// correspondence, where the search ball lies inside their ball, is the k-d tree's: the same
// iterations, transform and H to the last bit, in a room and in a corridor, from near and
// far starts; and the late iterations' searches are mostly answered from the lists.
TEST(RegistrationGicp, NeighborListSearchChangesNothing) {
  const Pose truth = make_pose(1.0, -2.0, 6.0, {0.5, -0.3, 0.1});
  const std::vector<std::pair<Cloud, Cloud>> scenes = {{room(41), transformed(room(42), truth.inverse())},
                                                       {corridor(43), transformed(corridor(44), truth.inverse())}};
  for (size_t sc = 0; sc < scenes.size(); ++sc)
    for (const Pose& start : {Pose::Identity(), make_pose(0.0, 0.0, 3.0, {0.8, 0.4, -0.1})})
      for (const bool reuse : {true, false}) {
        frame::GicpConfig on;
        on.reuse_correspondences = reuse;
        frame::GicpConfig off = on;
        off.neighbor_list_search = false;
        const frame::GicpResult a = frame::align_gicp(scenes[sc].first, scenes[sc].second, start, on);
        const frame::GicpResult b = frame::align_gicp(scenes[sc].first, scenes[sc].second, start, off);
        const std::string what = "scene " + std::to_string(sc) + (reuse ? " reuse" : " no reuse");
        expect_same_fit(a, b, what);
        EXPECT_EQ(a.searches, b.searches) << what;
        EXPECT_EQ(b.list_searches, 0u) << what;
        // The first linearisation has no last correspondence (the tree's alone); of the
        // others' searches, a third or more (early steps move points farther than the lists reach).
        EXPECT_GT(a.list_searches * 3, a.searches - scenes[sc].second.size()) << what;
        std::cout << what << ": " << a.list_searches << " of " << a.searches << " searches from the lists\n";
      }
}

// The radius query (the merge's confirmation sites) returns exactly the points a scan over
// every point finds, in ascending order.
TEST(RegistrationGicp, WithinRadiusMatchesAScan) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-50.0f, 50.0f);
  Cloud points;
  for (int i = 0; i < 2000; ++i) points.emplace_back(u(rng), u(rng), u(rng) * 0.1f);
  const frame::KdTree tree(points);
  for (int q = 0; q < 20; ++q) {
    const Eigen::Vector3f c(u(rng), u(rng), 0.0f);
    const float r2 = 20.0f * 20.0f;
    std::vector<uint32_t> scan;
    for (uint32_t i = 0; i < points.size(); ++i)
      if ((points[i] - c).squaredNorm() < r2) scan.push_back(i);
    ASSERT_FALSE(scan.empty());
    EXPECT_EQ(frame::within_radius(tree, c, r2), scan) << "query " << q;
  }
}

// knn_within gives knn's answer whenever its bound holds (the neighbours of the previous
// point, as the covariances use it), and also when it does not (it falls back).
TEST(RegistrationGicp, KnnWithinMatchesKnn) {
  const Cloud points = room(9);
  const frame::KdTree tree(points);
  const size_t k = 20;
  std::vector<uint32_t> a(k), b(k);
  std::vector<float> da(k), db(k);
  size_t bounded = 0;
  for (size_t i = 1; i < points.size(); ++i) {
    ASSERT_EQ(frame::knn(tree, points[i - 1], k, a.data(), da.data()), k);
    float bound = 0.0f;
    for (size_t j = 0; j < k; ++j) bound = std::max(bound, (points[a[j]] - points[i]).squaredNorm());
    // Every fourth query gets a bound too tight to hold.
    if (i % 4 == 0) bound *= 0.25f; else ++bounded;
    ASSERT_EQ(frame::knn_within(tree, points[i], k, 1.0001f * bound + 1e-10f, b.data(), db.data()), k);
    ASSERT_EQ(frame::knn(tree, points[i], k, a.data(), da.data()), k);
    for (size_t j = 0; j < k; ++j) ASSERT_FLOAT_EQ(db[j], da[j]) << "point " << i << " rank " << j;
  }
  EXPECT_GT(bounded, points.size() / 2);
}

// for_each_knn (a grid scan, the tree only where the scan cannot prove its answer) returns
// the tree's k nearest neighbours: at every rank the same distance, each index a distinct
// point at the distance reported, and the same indices wherever distances do not tie. On a
// room (dense walls), with a sparse far scatter added (neighbourhoods wider than the grid's
// block: the tree fall-back), every point doubled (exact ties), and clouds smaller than k.
// *by_layer (when given) gets how many queries the layer of cells around the block answered.
void expect_grid_knn_matches_tree(const Cloud& points, size_t k, size_t* by_layer = nullptr) {
  const frame::KdTree tree(points);
  std::vector<std::vector<uint32_t>> got(points.size());
  std::vector<std::vector<float>> got_d(points.size());
  std::vector<int> visits(points.size(), 0);
  const frame::KnnGrid grid(points, tree, k);
  grid.visit_cells(nullptr, 0, 0, [&](size_t i, const uint32_t* idx, const float* d2, size_t n) {
    got[i].assign(idx, idx + n);
    got_d[i].assign(d2, d2 + n);
    ++visits[i];
  });
  std::vector<uint32_t> idx(k);
  std::vector<float> d2(k);
  size_t identical = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    ASSERT_EQ(visits[i], 1) << "point " << i;
    const size_t n = frame::knn(tree, points[i], k, idx.data(), d2.data());
    ASSERT_EQ(got[i].size(), n) << "point " << i;
    std::vector<uint32_t> unique = got[i];
    std::sort(unique.begin(), unique.end());
    ASSERT_EQ(std::unique(unique.begin(), unique.end()), unique.end()) << "point " << i;
    for (size_t j = 0; j < n; ++j) {
      ASSERT_FLOAT_EQ(got_d[i][j], d2[j]) << "point " << i << " rank " << j;
      ASSERT_FLOAT_EQ((points[got[i][j]] - points[i]).squaredNorm(), d2[j]) << "point " << i << " rank " << j;
      const bool tied = (j > 0 && d2[j - 1] == d2[j]) || (j + 1 < n && d2[j + 1] == d2[j]) || j + 1 == n;
      if (!tied) {
        ASSERT_EQ(got[i][j], idx[j]) << "point " << i << " rank " << j;
      }
    }
    identical += std::equal(idx.begin(), idx.begin() + static_cast<std::ptrdiff_t>(n), got[i].begin());
  }
  std::cout << points.size() << " points, k " << k << ": " << identical << " identical lists, " << grid.answered_by_layer()
            << " answered by the layer, " << grid.answered_by_tree() << " by the tree\n";
  if (by_layer) *by_layer = grid.answered_by_layer();
}

// The grid scan's ranking keeps what a stable insertion keeps (the k smallest, ascending,
// an equal distance after the earlier one), on candidate lists with many exact ties, fewer
// candidates than k, and +inf; a NaN hands the list back to insertion (returns 0).
TEST(RegistrationGicp, RankedSelectionMatchesStableInsertion) {
  using frame::grid_knn_detail::kMaxRankedCandidates;
  using frame::grid_knn_detail::kRankPadding;
  std::mt19937 rng(3);
  std::vector<float> d(kRankPadding * ((kMaxRankedCandidates + kRankPadding - 1) / kRankPadding));
  std::vector<uint32_t> place(d.size());
  size_t with_ties = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const size_t n = 1 + rng() % kMaxRankedCandidates, k = 1 + rng() % 24;
    // Few distinct values in some lists (ties everywhere), continuous values in others.
    const int levels = trial % 3 == 0 ? 4 : 1000000;
    std::vector<float> in(n);
    for (auto& x : in) x = static_cast<float>(rng() % levels) * 0.01f;
    if (trial % 7 == 0) in[rng() % n] = std::numeric_limits<float>::infinity();
    std::vector<float> sorted_in = in;
    std::sort(sorted_in.begin(), sorted_in.end());
    with_ties += std::adjacent_find(sorted_in.begin(), sorted_in.end()) != sorted_in.end();
    // Reference: stable insertion of (distance, position).
    std::vector<std::pair<float, size_t>> ref;
    for (size_t a = 0; a < n; ++a) {
      if (ref.size() == k && !(in[a] < ref.back().first)) continue;
      if (ref.size() == k) ref.pop_back();
      auto at = std::upper_bound(ref.begin(), ref.end(), in[a],
                                 [](float x, const std::pair<float, size_t>& e) { return x < e.first; });
      ref.insert(at, {in[a], a});
    }
    std::copy(in.begin(), in.end(), d.begin());
    ASSERT_EQ(frame::grid_knn_detail::smallest_by_rank(d.data(), n, k, place.data()), std::min(n, k));
    std::vector<std::pair<float, size_t>> got(std::min(n, k), {-1.0f, n});
    for (size_t a = 0; a < n; ++a) {
      ASSERT_EQ(d[a], in[a]) << "trial " << trial << ": the distances are left as they were";
      if (place[a] < k) got[place[a]] = {in[a], a};
    }
    ASSERT_EQ(got, ref) << "trial " << trial << " n " << n << " k " << k;
  }
  EXPECT_GT(with_ties, 1000u);
  std::fill(d.begin(), d.end(), 1.0f);
  d[2] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(frame::grid_knn_detail::smallest_by_rank(d.data(), 5, 3, place.data()), 0u);
}

// The grid scan's candidate filter keeps exactly the indices a scalar scan keeps (those
// strictly below the limit, ascending), for every length around its four-at-a-time blocks,
// with +inf and NaN among the distances and limits that tie with some of them.
TEST(RegistrationGicp, SelectBelowMatchesAScan) {
  std::mt19937 rng(4);
  size_t kept_total = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const size_t m = static_cast<size_t>(trial % 101);
    std::vector<float> d(m);
    for (auto& x : d) x = static_cast<float>(rng() % 50) * 0.1f;
    if (m > 0 && trial % 5 == 0) d[rng() % m] = std::numeric_limits<float>::infinity();
    if (m > 0 && trial % 7 == 0) d[rng() % m] = std::numeric_limits<float>::quiet_NaN();
    const float limit = trial % 11 == 0 ? std::numeric_limits<float>::infinity() : static_cast<float>(rng() % 50) * 0.1f;
    std::vector<uint32_t> want;
    for (size_t j = 0; j < m; ++j)
      if (d[j] < limit) want.push_back(static_cast<uint32_t>(j));
    std::vector<uint32_t> sel(m + 1, 7777u);
    const size_t kept = frame::grid_knn_detail::select_below(d.data(), m, limit, sel.data());
    ASSERT_EQ(kept, want.size()) << "trial " << trial;
    ASSERT_TRUE(std::equal(want.begin(), want.end(), sel.begin())) << "trial " << trial;
    ASSERT_EQ(sel[m], 7777u) << "trial " << trial << ": nothing written past m";
    kept_total += kept;
  }
  EXPECT_GT(kept_total, 0u);
}

// The queries whose 3 x 3 x 3 block cannot prove the answer (about a quarter: the cell edge
// is the k-th distance's third quartile) are answered from the layer of cells around it
// wherever that proves it, with the tree's answer: on the room and the room with a far
// scatter, the layer answers some of them.
TEST(RegistrationGicp, GridKnnMatchesTheKdTree) {
  const Cloud dense = room(11);
  size_t by_layer = 0;
  expect_grid_knn_matches_tree(dense, 20, &by_layer);
  EXPECT_GT(by_layer, dense.size() / 50);
  expect_grid_knn_matches_tree(dense, 5, &by_layer);
  EXPECT_GT(by_layer, 0u);

  Cloud mixed = dense;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> far(-60.0f, 60.0f);
  for (int i = 0; i < 400; ++i) mixed.emplace_back(far(rng), far(rng), far(rng) * 0.1f);
  expect_grid_knn_matches_tree(mixed, 20, &by_layer);
  EXPECT_GT(by_layer, 0u);

  Cloud doubled;
  for (const auto& p : room(12)) doubled.push_back(p), doubled.push_back(p);
  expect_grid_knn_matches_tree(doubled, 20);

  const Cloud few(dense.begin(), dense.begin() + 7);
  expect_grid_knn_matches_tree(few, 20);
  expect_grid_knn_matches_tree(Cloud{Eigen::Vector3f(1, 2, 3)}, 20);
}

// Covariances from voxel moments see the same planes as the k nearest neighbours: on a
// room of walls, floor and pillars, the normal (the eps eigenvector) of most points
// agrees with the kNN one (those near an edge or a corner see the other surface in
// one and not the other), and the eigenvalues are (eps, 1, 1).
TEST(RegistrationGicp, MomentCovariancesAgreeWithKnnNormals) {
  const Cloud points = room(10);  // downsampled to 0.2 m
  const frame::KdTree tree(points);
  const frame::Covariances knn = frame::estimate_covariances(points, tree, 20, 1e-3, 0);
  const frame::Covariances mom = frame::estimate_covariances_from_moments(points, 0.2, 20, 1e-3);
  ASSERT_EQ(mom.size(), points.size());
  size_t agree = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> ek(knn[i]), em(mom[i]);
    ASSERT_NEAR(em.eigenvalues()(0), 1e-3, 1e-4) << "point " << i;
    ASSERT_NEAR(em.eigenvalues()(2), 1.0, 1e-4) << "point " << i;
    if (std::abs(ek.eigenvectors().col(0).dot(em.eigenvectors().col(0))) > std::cos(10.0 * M_PI / 180.0)) ++agree;
  }
  RecordProperty("normals_within_10deg", std::to_string(static_cast<double>(agree) / points.size()));
  EXPECT_GT(agree, 0.75 * points.size());  // 0.79 measured: points near edges and corners differ
  // And GICP on them recovers a known transform as well as with the kNN ones.
  const Pose truth = make_pose(1.0, -2.0, 6.0, {0.5, -0.3, 0.1});
  const frame::GicpConfig config;
  const auto t = frame::prepare_gicp_cloud_from_moments(room(1), 0.2, config);
  const auto s = frame::prepare_gicp_cloud_from_moments(transformed(room(2), truth.inverse()), 0.2, config);
  const frame::GicpResult r = frame::align_gicp(*t, *s, Pose::Identity(), config);
  EXPECT_TRUE(r.converged);
  EXPECT_LT(frame::translation_error(truth, r.T_target_source), 0.01);
  EXPECT_LT(frame::rotation_error_deg(truth, r.T_target_source), 0.1);
}

// A prepared cloud keeps its points in the k-d tree's leaf order: each point still has the
// covariance the estimators give it in the caller's order (the moment grid is anchored at
// the first point, so covariances computed after the reordering would differ), for the kNN
// and the moment covariances, with non-finite points dropped.
TEST(RegistrationGicp, PreparedCloudKeepsEachPointsCovariance) {
  Cloud points = room(27);
  points.insert(points.begin() + 5, Eigen::Vector3f(std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f));
  Cloud finite;
  for (const auto& p : points)
    if (p.allFinite()) finite.push_back(p);
  const frame::KdTree tree(finite);
  const frame::GicpConfig config;
  const frame::Covariances knn = frame::estimate_covariances(finite, tree, config.k_neighbors, config.plane_eps, 1);
  const frame::Covariances mom = frame::estimate_covariances_from_moments(finite, 0.2, config.k_neighbors, config.plane_eps);
  const frame::GicpCloudPtr a = frame::prepare_gicp_cloud(points, config);
  const frame::GicpCloudPtr b = frame::prepare_gicp_cloud_from_moments(points, 0.2, config);
  for (const auto* prepared : {a.get(), b.get()}) {
    const Cloud& got = frame::gicp_cloud_points(*prepared);
    const frame::Covariances& covs = frame::gicp_cloud_covariances(*prepared);
    const frame::Covariances& want = prepared == a.get() ? knn : mom;
    ASSERT_EQ(got.size(), finite.size());
    ASSERT_EQ(covs.size(), finite.size());
    size_t moved = 0;
    for (size_t i = 0; i < got.size(); ++i) {
      float d2 = 0.0f;
      const int64_t j = frame::nearest_within(tree, got[i], 1e-12f, &d2);
      ASSERT_GE(j, 0) << "point " << i;
      moved += static_cast<size_t>(j) != i;
      ASSERT_LT((covs[i] - want[static_cast<size_t>(j)]).cwiseAbs().maxCoeff(), 1e-5f) << "point " << i;
    }
    EXPECT_GT(moved, got.size() / 2);  // the order did change
  }
}

// A prepared cloud computes a covariance when a fit first pairs its point. Against a
// target with a second room 30 m off (never within the outlier distance), the fit leaves
// covariances uncomputed, and gives bit for bit the fit of clouds whose covariances were all
// computed first (the one-pass linearisation); every covariance, computed late or early, is
// bit for bit estimate_covariances()'s.
TEST(RegistrationGicp, LazyCovariancesChangeNothing) {
  const Pose truth = make_pose(1.0, -2.0, 5.0, {0.4, -0.3, 0.1});
  Cloud target = room(31);
  const Cloud far = transformed(room(32), make_pose(0.0, 0.0, 0.0, {30.0, 0.0, 0.0}));
  target.insert(target.end(), far.begin(), far.end());
  const Cloud source = transformed(room(33), truth.inverse());
  for (const int threads : {1, 2}) {
    frame::GicpConfig config;
    config.threads = threads;
    const frame::GicpCloudPtr t_lazy = frame::prepare_gicp_cloud(target, config);
    const frame::GicpCloudPtr s_lazy = frame::prepare_gicp_cloud(source, config);
    const frame::GicpCloudPtr t_eager = frame::prepare_gicp_cloud(target, config);
    const frame::GicpCloudPtr s_eager = frame::prepare_gicp_cloud(source, config);
    frame::gicp_cloud_covariances(*t_eager);
    frame::gicp_cloud_covariances(*s_eager);
    ASSERT_TRUE(frame::gicp_cloud_covariances_complete(*t_eager));
    const frame::GicpResult lazy = frame::align_gicp(*t_lazy, *s_lazy, Pose::Identity(), config);
    EXPECT_FALSE(frame::gicp_cloud_covariances_complete(*t_lazy)) << "the far room was never paired";
    const frame::GicpResult eager = frame::align_gicp(*t_eager, *s_eager, Pose::Identity(), config);
    EXPECT_LT(frame::translation_error(truth, lazy.T_target_source), 0.01);
    EXPECT_TRUE(lazy.T_target_source.matrix() == eager.T_target_source.matrix()) << threads << " threads";
    EXPECT_TRUE(lazy.H == eager.H) << threads << " threads";
    EXPECT_EQ(lazy.iterations, eager.iterations);
    EXPECT_EQ(lazy.searches, eager.searches);
    EXPECT_EQ(lazy.inliers, eager.inliers);
    EXPECT_EQ(lazy.rmse_m, eager.rmse_m);

    const frame::KdTree tree(target);
    const frame::Covariances want =
        frame::estimate_covariances(target, tree, config.k_neighbors, config.plane_eps, threads);
    const Cloud& pts = frame::gicp_cloud_points(*t_lazy);
    const frame::Covariances& late = frame::gicp_cloud_covariances(*t_lazy);
    const frame::Covariances& early = frame::gicp_cloud_covariances(*t_eager);
    ASSERT_EQ(late.size(), target.size());
    for (size_t i = 0; i < pts.size(); ++i) {
      float d2 = 0.0f;
      const int64_t j = frame::nearest_within(tree, pts[i], 1e-12f, &d2);
      ASSERT_GE(j, 0) << "point " << i;
      ASSERT_TRUE(late[i] == want[static_cast<size_t>(j)]) << "point " << i;
      ASSERT_TRUE(early[i] == want[static_cast<size_t>(j)]) << "point " << i;
    }
  }
}

TEST(RegistrationGicp, MinEigenvalueIsSmallInAStraightCorridor) {
  const frame::GicpConfig config;
  const Pose small = make_pose(0.0, 0.0, 1.0, {0.05, 0.05, 0.0});
  const frame::GicpResult in_room =
      frame::align_gicp(room(5), transformed(room(6), small.inverse()), Pose::Identity(), config);
  const frame::GicpResult in_corridor =
      frame::align_gicp(corridor(5), transformed(corridor(6), small.inverse()), Pose::Identity(), config);
  RecordProperty("min_eigenvalue_room", std::to_string(in_room.min_eigenvalue));
  RecordProperty("min_eigenvalue_corridor", std::to_string(in_corridor.min_eigenvalue));
  std::cout << "min_eigenvalue room " << in_room.min_eigenvalue << " corridor "
            << in_corridor.min_eigenvalue << "\n";
  // A point on a plane gives ~1/(2 eps) = 500 along its normal and ~0.5 along the plane.
  EXPECT_GT(in_room.min_eigenvalue, 20.0);
  EXPECT_LT(in_corridor.min_eigenvalue, 1.0);
  EXPECT_GT(in_room.min_eigenvalue, 50.0 * in_corridor.min_eigenvalue);
}

TEST(RegistrationGicp, DegenerateInputsReturnTheInitialGuess) {
  const frame::GicpConfig config;
  const Pose T0 = make_pose(0, 0, 10, {1, 2, 3});
  const frame::GicpResult r = frame::align_gicp(Cloud{}, room(7), T0, config);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.inliers, 0u);
  EXPECT_LT(frame::translation_error(T0, r.T_target_source), 1e-12);
  // Nothing within max_correspondence_m: no inliers, no crash.
  const frame::GicpResult far = frame::align_gicp(room(7), room(8), make_pose(0, 0, 0, {100, 0, 0}), config);
  EXPECT_EQ(far.inliers, 0u);
}

}  // namespace
