// Building a robot's side from a recorded sequence, and the offline merge of two
// sequences (what `frame merge` runs). The daemon does the same incrementally.
#pragma once

#include "core/io/sequence.hpp"
#include "core/pipeline/merge.hpp"

#include <functional>
#include <optional>

namespace frame {

struct BuildOptions {
  double map_voxel_m = 0.1;   // voxel of the accumulated map
  size_t first = 0;           // keyframe range [first, last) of the sequence
  size_t last = SIZE_MAX;
  // Re-expresses the poses in another map frame: pose = reframe * T_map_sensor. Used to
  // give a robot of a recorded sequence its own gravity-aligned frame.
  Pose reframe = Pose::Identity();
  // Optional per-scan hook (for example thinning to another sensor model in tests).
  std::function<Cloud(const Cloud&)> scan_filter;
  int threads = 0;            // OpenMP threads for loading + descriptors, 0 = default
};

struct BuildStats {
  size_t keyframes = 0;
  size_t skipped_scans = 0;   // corrupt or truncated scans, reported with a warning
  // Reading, describing and inserting overlap (build_robot_map()): load_ms is the wall time
  // of all of it, descriptors_ms the time spent describing and moving scans, summed over
  // the threads (a part of load_ms's work, not an addition to it).
  double load_ms = 0.0;
  double descriptors_ms = 0.0;
  // Wall time inserting into the voxel map (serial, on one thread, overlapping the others'
  // reading and describing): when it is close to load_ms, the insertion bounds the loading.
  double insert_ms = 0.0;
};

// Reads every scan, computes its descriptor and accumulates it into the voxel map.
RobotMap build_robot_map(const Sequence& seq, const DescriptorBackend& backend,
                         const BuildOptions& options, BuildStats* stats = nullptr);

// The same from scans held anywhere: scan(k) returns scan k (it may throw InputError to
// have it skipped), poses[k] its pose. `sensor` is estimated from the data when unknown.
using ScanSource = std::function<Cloud(size_t k)>;
RobotMap build_robot_map(const ScanSource& scan, const std::vector<Pose>& poses,
                         const std::optional<SensorInfo>& sensor, const DescriptorBackend& backend,
                         const BuildOptions& options, BuildStats* stats = nullptr);

// Re-expresses a whole robot side in another frame: poses and map (T * everything).
// Descriptors do not change: they only depend on the keyframes' roll and pitch.
RobotMap transform_robot_map(const RobotMap& robot, const Pose& T);

// A recorded peer's answers to sphere requests: its map's points within r of its keyframe
// (nullopt for a keyframe it does not have), as the daemon's peer cuts them. `peer` must
// outlive the request.
SphereRequest peer_spheres(const RobotMap& peer);

// The offline merge: peer spheres are cut from the peer's own map (peer_spheres()).
MergeOutcome merge_robot_maps(const RobotMap& own, const RobotMap& peer,
                              const DescriptorBackend& backend, const MergeConfig& config);

}  // namespace frame
