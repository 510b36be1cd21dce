// Building a robot's side from a recorded sequence, and the offline merge of two
// sequences (what `frame merge` runs). The daemon does the same incrementally.
#pragma once

#include "core/io/sequence.hpp"
#include "core/pipeline/merge.hpp"

#include <functional>

namespace frame {

struct BuildOptions {
  double map_voxel_m = 0.1;   // voxel of the accumulated map
  size_t first = 0;           // keyframe range [first, last) of the sequence
  size_t last = SIZE_MAX;
  // Optional per-scan hook (for example thinning to another sensor model in tests).
  std::function<Cloud(const Cloud&)> scan_filter;
};

struct BuildStats {
  size_t keyframes = 0;
  size_t skipped_scans = 0;   // corrupt or truncated scans, reported with a warning
  double load_ms = 0.0;
  double descriptors_ms = 0.0;
};

// Reads every scan, computes its descriptor and accumulates it into the voxel map.
RobotMap build_robot_map(const Sequence& seq, const DescriptorBackend& backend,
                         const BuildOptions& options, BuildStats* stats = nullptr);

// The offline merge: peer spheres are cut from the peer's own map, as the daemon's peer
// would on request. Poses of `peer` may be re-expressed (T_extra applied on the left).
MergeOutcome merge_robot_maps(const RobotMap& own, const RobotMap& peer,
                              const DescriptorBackend& backend, const MergeConfig& config);

}  // namespace frame
