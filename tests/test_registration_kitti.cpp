// GICP on the real KITTI 00 pairs (../shared/data/kitti00), from identity, against the
// survey-grade ground truth and against PCL's GICP on the same inputs.
#include "bench/pcl_gicp_baseline.hpp"
#include "core/io/frame_indexed.hpp"
#include "core/io/sequence.hpp"
#include "core/registration/gicp.hpp"
#include "core/registration/grid_knn.hpp"
#include "core/registration/kdtree.hpp"
#include "core/submap/voxel.hpp"
#include "test_util.hpp"


#include <gtest/gtest.h>


namespace {

using frame::Cloud;
using frame::Pose;

// Shared by both GICPs: same inputs, same neighbourhoods, same outlier distance.
constexpr double kVoxel = 0.25;
constexpr double kMaxCorrespondence = 1.0;
constexpr int kNeighbors = 20;
constexpr int kMaxIterations = 64;

std::string scan_path(int frame_index) {
  return frame::indexed_scan_path(frame::test::data_path("kitti00/scans"), frame_index);
}

frame::GicpConfig frame_config() {
  frame::GicpConfig c;
  c.k_neighbors = kNeighbors;
  c.max_correspondence_m = kMaxCorrespondence;
  c.max_iterations = kMaxIterations;
  return c;
}

TEST(RegistrationKitti, GicpFromIdentityMatchesGroundTruthAndBeatsPcl) {
  FRAME_REQUIRE_DATA("kitti00/pairs.txt");
  const std::vector<frame::ScanPair> pairs = frame::read_scan_pairs(frame::test::data_path("kitti00/pairs.txt"));
  ASSERT_EQ(pairs.size(), 5u);
  const frame::GicpConfig config = frame_config();
  for (const frame::ScanPair& p : pairs) {
    const Cloud target = frame::voxel_downsample(frame::load_cloud(scan_path(p.target)), kVoxel);
    const Cloud source = frame::voxel_downsample(frame::load_cloud(scan_path(p.source)), kVoxel);
    const frame::GicpResult r = frame::align_gicp(target, source, Pose::Identity(), config);
    const Pose T_pcl = frame::baseline::pcl_gicp(frame::baseline::to_pcl(target), frame::baseline::to_pcl(source), config);

    const double te = frame::translation_error(p.T_target_source, r.T_target_source);
    const double re = frame::rotation_error_deg(p.T_target_source, r.T_target_source);
    const double te_pcl = frame::translation_error(p.T_target_source, T_pcl);
    const double re_pcl = frame::rotation_error_deg(p.T_target_source, T_pcl);
    const std::string name = std::to_string(p.target) + "-" + std::to_string(p.source);
    std::cout << "pair " << name << " points " << target.size() << "/" << source.size()
              << " frame: t " << te * 100 << " cm r " << re << " deg it " << r.iterations
              << " inliers " << r.inlier_ratio << " rmse " << r.rmse_m << " min_eig "
              << r.min_eigenvalue << " | pcl: t " << te_pcl * 100 << " cm r " << re_pcl << " deg\n";
    RecordProperty("t_err_cm_" + name, std::to_string(te * 100));
    RecordProperty("t_err_cm_pcl_" + name, std::to_string(te_pcl * 100));
    EXPECT_TRUE(r.converged) << name;
    EXPECT_LE(te, 0.06) << name;
    EXPECT_LE(re, 0.2) << name;
    EXPECT_LE(te, te_pcl + 0.01) << name;
  }
}

// On real scans the covariances' grid neighbour search returns the k-d tree's neighbours
// (same distances rank by rank, same indices where distances do not tie), and keeping
// correspondences between searches gives the same registration to the last bit with fewer
// searches.
TEST(RegistrationKitti, GridNeighboursAndReusedCorrespondencesChangeNothing) {
  FRAME_REQUIRE_DATA("kitti00/pairs.txt");
  const std::vector<frame::ScanPair> pairs = frame::read_scan_pairs(frame::test::data_path("kitti00/pairs.txt"));
  ASSERT_FALSE(pairs.empty());
  const frame::ScanPair& p = pairs.front();
  const Cloud target = frame::voxel_downsample(frame::load_cloud(scan_path(p.target)), kVoxel);
  const Cloud source = frame::voxel_downsample(frame::load_cloud(scan_path(p.source)), kVoxel);

  const frame::KdTree tree(target);
  const size_t k = kNeighbors;
  std::vector<std::vector<uint32_t>> got(target.size());
  std::vector<std::vector<float>> got_d(target.size());
  frame::for_each_knn(target, tree, k, 0, [&](size_t i, const uint32_t* idx, const float* d2, size_t n) {
    got[i].assign(idx, idx + n);
    got_d[i].assign(d2, d2 + n);
  });
  std::vector<uint32_t> idx(k);
  std::vector<float> d2(k);
  size_t identical = 0;
  for (size_t i = 0; i < target.size(); ++i) {
    ASSERT_EQ(frame::knn(tree, target[i], k, idx.data(), d2.data()), k);
    ASSERT_EQ(got[i].size(), k) << "point " << i;
    for (size_t j = 0; j < k; ++j) ASSERT_FLOAT_EQ(got_d[i][j], d2[j]) << "point " << i << " rank " << j;
    identical += got[i] == idx;
  }
  EXPECT_GE(identical, target.size() * 999 / 1000);  // ties of exactly equal distances are rare

  frame::GicpConfig on = frame_config(), off = frame_config();
  off.reuse_correspondences = false;
  const frame::GicpResult a = frame::align_gicp(target, source, Pose::Identity(), on);
  const frame::GicpResult b = frame::align_gicp(target, source, Pose::Identity(), off);
  std::cout << "pair " << p.target << "-" << p.source << ": " << identical << "/" << target.size()
            << " identical neighbour lists; " << a.iterations << " iterations, " << a.searches
            << " correspondence searches instead of " << b.searches << " (" << a.list_searches
            << " from the neighbour lists)\n";
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_TRUE(a.T_target_source.matrix() == b.T_target_source.matrix());
  EXPECT_TRUE(a.H == b.H);
  EXPECT_LT(a.searches, b.searches);
}

}  // namespace
