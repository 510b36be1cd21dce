// `frame simulate` as a library: a procedural world, a team of robots driving through it,
// their LiDAR scans and the exact ground truth, written as sequence directories
// (core/io/sequence.hpp). Tests and benchmarks call these in-process.
//
//   SimConfig c;  c.robots = 2;  c.keyframes = 100;  c.seed = 3;
//   SimOutput sim = simulate(c);                  // world, trajectories and scans in memory
//   write_simulation(sim, "/tmp/sim");            // <dir>/robot1/{poses.txt,velodyne/,...}
//   Pose T_12 = ground_truth_between(sim, 0, 1);  // maps robot2's map frame into robot1's
#pragma once

#include "core/common/types.hpp"
#include "sim/lidar.hpp"
#include "sim/world.hpp"

#include <map>
#include <string>
#include <vector>

namespace frame::sim {

enum class Platform { Ground, Aerial };
Platform parse_platform(const std::string& name);  // "ground" | "aerial"; throws std::invalid_argument
std::string platform_name(Platform p);

// How the robots' paths relate to each other.
enum class PathMode {
  Overlap,   // stretches of one exploration route; consecutive robots share `overlap` of it
  Parallel,  // the same stretch of the (wide) main drift, side by side: no shared point,
             // same place seen (the paper's M3/M4 case)
  Gallery,   // robot 1 drives the main drift; the others come up side galleries and stop
             // short of the junction, looking into the main drift (no shared point)
  Disjoint,  // separate regions of the network, too far apart to ever see the same wall
};
PathMode parse_path_mode(const std::string& name);  // overlap | parallel | gallery | disjoint
std::string path_mode_name(PathMode m);

struct SimConfig {
  WorldConfig world;                 // world.seed is ignored: `seed` below drives everything
  uint64_t seed = 7;
  int robots = 3;
  std::vector<std::string> names;    // empty -> robot1..robotN
  std::vector<std::string> sensors = {"vlp16"};             // cycled over the robots
  std::vector<std::string> platforms = {"ground", "aerial"};  // cycled over the robots
  int keyframes = 300;               // per robot
  double keyframe_spacing_m = 1.0;   // path length between keyframes
  PathMode mode = PathMode::Overlap;
  double overlap = 0.3;              // Overlap mode: fraction of a robot's path shared with the next
  bool opposite = false;             // every second robot drives its stretch backwards (~180 deg yaw)
  double parallel_separation_m = 3.0;  // Parallel mode: lateral distance between neighbours
  double gallery_standoff_m = 3.0;     // Gallery mode: stop this far before the main drift's wall
  double disjoint_separation_m = 0.0;  // Disjoint mode: min distance between regions; 0 = sum of max ranges + 10 m
  double drift = 0.0;                // odometry drift: translation error per metre travelled (0.01 = 1%);
                                     // heading random walk of drift/2 rad per metre. Ground truth stays exact.
  // Sensor overrides, applied to every robot (<= 0, or < 0 for noise and dropout: model default).
  double hres_deg = 0.0;
  double max_range_m = 0.0;
  double range_noise_m = -1.0;
  double dropout = -1.0;
};

// Throws std::invalid_argument with a clear message for a bad configuration.
void validate(const SimConfig& config);

// Ready-made cases for the merge tests (vlp16 ground robots, 1 m keyframes, `keyframes` each):
//   "overlap"   2 robots, 40% of the path shared, different starts and headings
//   "opposite"  2 robots driving the same straight stretch of the main drift in opposite
//               directions (0.5 m apart): ~180 deg yaw between their map frames
//   "parallel"  2 robots side by side 4 m apart in a wide drift: no shared trajectory
//               point, same walls seen (the paper's M3/M4 case)
//   "gallery"   robot 1 in the main drift, robot 2 in a side gallery looking into it
//   "team4"     4 robots, heterogeneous sensors and platforms, chained overlaps (recursive merge)
//   "disjoint"  2 robots in regions too far apart to see the same wall (max range 40 m)
// Throws std::invalid_argument for another name.
SimConfig scenario_config(const std::string& name, uint64_t seed = 7, int keyframes = 120);

struct SimRobot {
  std::string name;
  Platform platform = Platform::Ground;
  LidarModel lidar;
  Pose T_world_robot = Pose::Identity();  // the robot's map frame: its start, gravity-aligned
  std::vector<Pose> poses_gt;   // exact T_map_sensor of every keyframe
  std::vector<Pose> poses;      // T_map_sensor as written to poses.txt (drift applied)
  std::vector<double> times;    // seconds since the start
  std::vector<SimScan> scans;   // sensor frame; empty until rendered
  uint64_t noise_seed = 0;      // fixes range noise and dropouts of every scan
  Pose T_world_sensor(size_t k) const { return T_world_robot * poses_gt[k]; }
};

struct SimOutput {
  SimConfig config;
  SimWorld world;
  std::vector<SimRobot> robots;
};

// World and trajectories only (cheap); scans are rendered on demand.
SimOutput plan_simulation(const SimConfig& config);
// Renders scan k of robot r (deterministic: same result whatever the threading).
SimScan render_robot_scan(const SimOutput& sim, size_t r, size_t k, bool parallel = true);
// Fills every robot's scans (OpenMP over scans).
void render_all_scans(SimOutput& sim);
// plan_simulation + render_all_scans.
SimOutput simulate(const SimConfig& config);

// Writes <dir>/<robot>/{poses.txt, poses_gt.txt, times.txt, sensor.yaml, velodyne/NNNNNN.bin}
// and <dir>/ground_truth.yaml (last, so its presence means the output is complete).
// Scans not held in `sim` are rendered on the fly, a few at a time, so the CLI never holds
// a whole run in memory. Throws std::runtime_error when a file cannot be written.
void write_simulation(const SimOutput& sim, const std::string& dir);

// Ground truth between two robots' map frames: p_a = T * p_b.
Pose ground_truth_between(const SimOutput& sim, size_t a, size_t b);

// Reads T_world_robot of every robot from <dir>/ground_truth.yaml.
std::map<std::string, Pose> read_ground_truth(const std::string& dir);

// Robot r's scans (rendered if absent) in its own map frame, one point per voxel.
Cloud robot_map_cloud(const SimOutput& sim, size_t r, double voxel_m = 0.1);

// Dense clouds for scale benchmarks, without raycasting: n_points sampled on the rough
// walls. sample_world_surface: the whole network, world frame. sample_robot_map: the walls
// within radius_m of robot r's trajectory, in its map frame (a "map" as a SLAM run would
// build it). Deterministic in seed; OpenMP inside.
Cloud sample_world_surface(const SimWorld& world, size_t n_points, uint64_t seed);
Cloud sample_robot_map(const SimOutput& sim, size_t r, size_t n_points, double radius_m, uint64_t seed);

// Smallest distance between the trajectories of robots a and b (world frame).
double trajectory_distance(const SimOutput& sim, size_t a, size_t b);

}  // namespace frame::sim
