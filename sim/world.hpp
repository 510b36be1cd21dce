// Procedural worlds: a network of straight tunnel stretches, evaluated as an implicit
// clearance function (positive in free space, ~distance to the nearest wall) so that rays
// can be sphere-traced. A 2D spatial hash limits each evaluation to the few stretches
// near the point; a bounded noise term makes the walls rough.
#pragma once

#include "core/common/types.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace frame::sim {

enum class WorldType { Mine, Corridors };

// Parses "mine" / "corridors"; throws std::invalid_argument otherwise.
WorldType parse_world_type(const std::string& name);
std::string world_type_name(WorldType t);

struct WorldConfig {
  WorldType type = WorldType::Mine;
  double length_m = 1000.0;      // total tunnel length to generate (few 100 m .. several km)
  uint64_t seed = 1;
  double min_width_m = 3.0;      // side galleries / drifts: width range
  double max_width_m = 10.0;
  double min_height_m = 3.0;
  double max_height_m = 6.0;
  double main_width_m = 0.0;     // width of the main drift; 0 = drawn from [6, max_width]
  double main_length_m = 0.0;    // length of the main drift; 0 = a third of length_m
  double main_turn_deg = 20.0;   // max heading change between main-drift stretches (0 = straight)
  bool chamber = true;           // one large chamber on the main drift
  double roughness = 1.0;        // scales the wall noise (0 = smooth walls)
};

// One straight stretch between two graph nodes. a, b are floor-centre points (z = floor).
struct Tunnel {
  int node_a = 0, node_b = 0;
  Eigen::Vector3d a, b;
  double width = 4.0, height = 4.0;
  bool arched = true;            // D-shaped profile (mine) or box profile (corridor)
  bool chamber = false;
  Eigen::Vector2d dir2{1, 0};    // unit xy direction a -> b (derived)
  double len2d = 0.0;            // xy length (derived)
  double length() const { return (b - a).norm(); }
};

struct Node {
  Eigen::Vector3d pos;           // floor centre
  std::vector<int> tunnels;      // incident tunnel indices
};

// Wall noise: a few octaves of value noise; amplitude in metres, scale in metres.
struct NoiseOctave {
  double amplitude = 0.0;
  double scale = 1.0;
};

struct SimWorld {
  WorldConfig config;
  std::vector<Node> nodes;
  std::vector<Tunnel> tunnels;
  std::vector<int> main_drift;   // node chain of the main drift, in order
  std::vector<NoiseOctave> noise;
  double noise_bound = 0.0;      // max |noise| (sum of amplitudes)
  double noise_lipschitz = 0.0;  // bound on the noise gradient
  uint64_t noise_seed = 0;
  // Spatial hash (CSR): cell (ix, iy) -> tunnels whose influence region touches it.
  double cell_m = 6.0;
  Eigen::Vector2d grid_min{0, 0};
  int grid_nx = 0, grid_ny = 0;
  std::vector<int> cell_begin;   // size nx*ny+1
  std::vector<int> cell_items;
  double total_length_m() const;
};

// Builds the world; deterministic in config (including the seed).
SimWorld make_world(const WorldConfig& config);

// Smooth clearance (no wall noise) and the height above the floor of the stretch that
// gives it. clearance <= 0 in rock. -1e9 outside every stretch's influence region.
struct Clearance {
  double f = -1e9;
  double above_floor = 0.0;
  int tunnel = -1;
};
Clearance smooth_clearance(const SimWorld& w, const Eigen::Vector3d& p);

// Wall displacement at p (metres, |n| <= noise_bound); the rough wall is where
// smooth_clearance - wall_noise = 0. Floors are rougher near the walls than in the middle.
double wall_noise(const SimWorld& w, const Eigen::Vector3d& p, double above_floor);

// Clearance with the rough walls.
double clearance(const SimWorld& w, const Eigen::Vector3d& p);

// Distance along the unit direction dir from origin to the first wall, or a negative value
// when nothing is hit within max_range (or the origin is in rock).
double raycast(const SimWorld& w, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double max_range);

// A rock "albedo" in [0, 1] at a world point, used for the intensity channel.
double albedo(const SimWorld& w, const Eigen::Vector3d& p);

// Distance in the xy plane between two 2D segments (used by the generator and paths).
double segment_distance_2d(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1, const Eigen::Vector2d& q0,
                           const Eigen::Vector2d& q1);

}  // namespace frame::sim
