// Frame-indexed files, as in ../shared/data/kitti00: scans named by their frame number
// (scans/NNNNNN.bin or .pcd), `poses.txt` lines "frame T(3x4)" and `pairs.txt` lines
// "target source T_target_source(3x4)". Comments (#) and blank lines are skipped.
#pragma once

#include "core/common/types.hpp"

#include <string>
#include <vector>

namespace frame {

struct IndexedPose {
  int frame = 0;
  Pose T = Pose::Identity();
};

struct ScanPair {
  int target = 0, source = 0;
  Pose T_target_source = Pose::Identity();  // p_target = T * p_source
};

// Throw InputError naming the file and the line.
std::vector<IndexedPose> read_indexed_poses(const std::string& path);
std::vector<ScanPair> read_scan_pairs(const std::string& path);

// dir/NNNNNN.bin when it exists, else dir/NNNNNN.pcd.
std::string indexed_scan_path(const std::string& dir, int frame);

}  // namespace frame
