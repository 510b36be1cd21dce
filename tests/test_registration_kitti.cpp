// GICP on the real KITTI 00 pairs (../shared/data/kitti00), from identity, against the
// survey-grade ground truth and against PCL's GICP on the same inputs.
#include "bench/pcl_gicp_baseline.hpp"
#include "core/io/frame_indexed.hpp"
#include "core/io/sequence.hpp"
#include "core/registration/gicp.hpp"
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

}  // namespace
