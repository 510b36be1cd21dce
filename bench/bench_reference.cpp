// How far balm's reference poses are from agreeing with themselves where two robots' maps
// meet: the floor under any merge's error measured against them (issue 13's accuracy target,
// median 0.10 m / 0.15 deg on balm).
//
//   OMP_WAIT_POLICY=passive nice build/bench/bench_reference [--step 10] [--voxel 0.5] [--radius 25]
//
// For each seam s (every `step` scans in [30, n - 30)), robot A holds scans [0, s) and robot B
// scans [s, n), both mapped with the reference poses in the world frame, so the reference
// T_A_B is the identity. At the nearest cross-robot keyframe pair, both maps' spheres (the
// merge's refinement radius and voxel) are aligned from the identity by two independent GICP
// implementations, FRAME's and PCL's, and again by FRAME's from a start 0.3 m and 1 deg off.
// Printed per seam: how far each fit moves B's keyframe from where the reference puts it
// (m), and its rotation from the identity (deg). Where both implementations, and the
// perturbed start, land on one transform away from the identity, the reference poses
// disagree with the data there by that much, and a merge judged against them cannot be
// judged finer.
// Not a Google Benchmark: it measures the data, not time.
#include "bench/data_dir.hpp"
#include "bench/pcl_gicp_baseline.hpp"
#include "bench/scoreboard.hpp"
#include "bench/stats.hpp"
#include "core/submap/voxel.hpp"

#include <cstdlib>
#include <filesystem>
#include <iostream>

using namespace frame;
using bench::median;
using bench::quantile;

namespace {

struct SeamFit {
  size_t seam = 0;
  int own = -1, peer = -1;       // the nearest cross-robot keyframe pair
  double apart_m = 0.0;          // their distance
  double ours_m = 0, ours_deg = 0, pcl_m = 0, pcl_deg = 0, perturbed_m = 0, perturbed_deg = 0;
  double ours_vs_pcl_m = 0;      // where the two implementations put B's keyframe apart
};

}  // namespace

int main(int argc, char** argv) {
  size_t step = 10;
  double voxel = 0.5, radius = 25.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--step" && i + 1 < argc) step = std::max(1, std::atoi(argv[++i]));
    else if (a == "--voxel" && i + 1 < argc) voxel = std::atof(argv[++i]);
    else if (a == "--radius" && i + 1 < argc) radius = std::atof(argv[++i]);
    else {
      std::cerr << "usage: bench_reference [--step N] [--voxel M] [--radius M]\n";
      return 2;
    }
  }
  if (!(voxel > 0.0) || !(radius > voxel)) {
    std::cerr << "bench_reference: --voxel must be > 0 and --radius larger than it\n";
    return 2;
  }
  const std::string dir = bench::data_dir() + "/balm";
  if (!std::filesystem::exists(dir + "/poses.txt")) {
    std::printf("bench_reference: %s not found (../shared/data absent): nothing measured\n", dir.c_str());
    return 0;
  }
  const Sequence seq = open_sequence(dir);
  const size_t n = seq.poses.size();
  std::vector<Cloud> scans(n);
#pragma omp parallel for schedule(dynamic)
  for (size_t k = 0; k < n; ++k) scans[k] = load_scan(seq, k);

  GicpConfig gc;  // as the merge's refinement fits at this voxel
  gc.max_correspondence_m = std::max(gc.max_correspondence_m, 2.0 * voxel);
  Pose perturbation = Pose::Identity();
  perturbation.linear() = Rz(1.0 * M_PI / 180.0);
  perturbation.translation() = Eigen::Vector3d(0.3, 0.0, 0.0);

  std::printf("balm reference at the seams: %zu scans, spheres %.1f m at %.2f m voxels\n", n, radius, voxel);
  std::printf("  seam  own peer apart_m | frame_m frame_deg | pcl_m  pcl_deg | perturbed_m perturbed_deg | frame_vs_pcl_m\n");
  std::vector<SeamFit> fits;
  for (size_t seam = 30; seam + 30 <= n; seam += step) {
    VoxelMap A(0.1), B(0.1);
    for (size_t k = 0; k < n; ++k) (k < seam ? A : B).insert(scans[k], seq.poses[k]);
    SeamFit f;
    f.seam = seam;
    f.apart_m = INFINITY;
    for (size_t i = 0; i < seam; ++i)
      for (size_t j = seam; j < n; ++j) {
        const double d = (seq.poses[i].translation() - seq.poses[j].translation()).norm();
        if (d < f.apart_m) f.apart_m = d, f.own = static_cast<int>(i), f.peer = static_cast<int>(j);
      }
    const Eigen::Vector3d at = seq.poses[f.peer].translation();
    const Cloud own = voxel_downsample(A.sphere(seq.poses[f.own].translation(), radius), voxel);
    const Cloud peer = voxel_downsample(B.sphere(at, radius), voxel);
    const Pose ours = align_gicp(own, peer, Pose::Identity(), gc).T_target_source;
    const Pose pcl = baseline::pcl_gicp(baseline::to_pcl(own), baseline::to_pcl(peer), gc);
    const Pose perturbed = align_gicp(own, peer, perturbation, gc).T_target_source;
    auto moved = [&](const Pose& T) { return (T * at - at).norm(); };
    f.ours_m = moved(ours), f.ours_deg = rotation_error_deg(Pose::Identity(), ours);
    f.pcl_m = moved(pcl), f.pcl_deg = rotation_error_deg(Pose::Identity(), pcl);
    f.perturbed_m = moved(perturbed), f.perturbed_deg = rotation_error_deg(Pose::Identity(), perturbed);
    f.ours_vs_pcl_m = (ours * at - pcl * at).norm();
    std::printf("  %4zu %4d %4d %7.2f | %7.3f %9.3f | %6.3f %8.3f | %11.3f %13.3f | %.3f\n", f.seam, f.own, f.peer,
                f.apart_m, f.ours_m, f.ours_deg, f.pcl_m, f.pcl_deg, f.perturbed_m, f.perturbed_deg, f.ours_vs_pcl_m);
    std::fflush(stdout);
    fits.push_back(f);
  }
  auto column = [&](double SeamFit::*m) {
    std::vector<double> v;
    for (const SeamFit& f : fits) v.push_back(f.*m);
    return v;
  };
  std::printf("median (p90) over %zu seams: FRAME moves B's keyframe %.3f (%.3f) m / %.3f (%.3f) deg; PCL %.3f (%.3f) m / "
              "%.3f (%.3f) deg; from the perturbed start %.3f (%.3f) m; FRAME vs PCL %.3f (%.3f) m\n",
              fits.size(), median(column(&SeamFit::ours_m)), quantile(column(&SeamFit::ours_m), 0.9),
              median(column(&SeamFit::ours_deg)), quantile(column(&SeamFit::ours_deg), 0.9),
              median(column(&SeamFit::pcl_m)), quantile(column(&SeamFit::pcl_m), 0.9),
              median(column(&SeamFit::pcl_deg)), quantile(column(&SeamFit::pcl_deg), 0.9),
              median(column(&SeamFit::perturbed_m)), quantile(column(&SeamFit::perturbed_m), 0.9),
              median(column(&SeamFit::ours_vs_pcl_m)), quantile(column(&SeamFit::ours_vs_pcl_m), 0.9));
  return 0;
}
