// `frame simulate`: writes a simulated multi-robot run as sequence directories.
#include "daemon/commands.hpp"
#include "sim/simulate.hpp"

#include <chrono>
#include <iostream>
#include <memory>
#include <sstream>

namespace frame::cli {

namespace {

struct SimulateOptions {
  sim::SimConfig config;
  std::string world = "mine", mode = "overlap", out;
  std::string sensors = "vlp16", platforms = "ground,aerial", names;
  bool no_chamber = false;
  bool quiet = false;
};

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto b = item.find_first_not_of(" \t"), e = item.find_last_not_of(" \t");
    if (b == std::string::npos) throw std::invalid_argument("empty entry in list \"" + s + "\"");
    out.push_back(item.substr(b, e - b + 1));
  }
  return out;
}

int run_simulate(SimulateOptions& o) {
  using Clock = std::chrono::steady_clock;
  sim::SimConfig& c = o.config;
  try {
    c.world.type = sim::parse_world_type(o.world);
    c.mode = sim::parse_path_mode(o.mode);
    c.sensors = split_list(o.sensors);
    c.platforms = split_list(o.platforms);
    c.names = o.names.empty() ? std::vector<std::string>{} : split_list(o.names);
    c.world.chamber = !o.no_chamber;
    sim::validate(c);
  } catch (const std::invalid_argument& e) {
    std::cerr << "frame simulate: " << e.what() << "\n";
    return kExitBadInput;
  }
  const auto t0 = Clock::now();
  sim::SimOutput s;
  try {
    s = sim::plan_simulation(c);
  } catch (const std::exception& e) {
    // The layout cannot hold the requested paths: a bad combination of options.
    std::cerr << "frame simulate: " << e.what() << "\n";
    return kExitBadInput;
  }
  try {
    sim::write_simulation(s, o.out);
  } catch (const std::exception& e) {
    std::cerr << "frame simulate: " << e.what() << "\n";
    return kExitRuntime;
  }
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  if (!o.quiet) {
    std::cout << "world " << sim::world_type_name(c.world.type) << ": " << s.world.tunnels.size() << " tunnels, "
              << static_cast<int>(s.world.total_length_m()) << " m; mode " << sim::path_mode_name(c.mode) << "\n";
    for (const auto& r : s.robots)
      std::cout << "  " << r.name << " (" << sim::platform_name(r.platform) << ", " << r.lidar.name << "): "
                << r.poses.size() << " keyframes -> " << o.out << "/" << r.name << "\n";
    std::cout << "ground truth: " << o.out << "/ground_truth.yaml (" << secs << " s)\n";
  }
  return kExitOk;
}

}  // namespace

void add_simulate_command(CLI::App& app, Status& status) {
  auto opt = std::make_shared<SimulateOptions>();
  sim::SimConfig& c = opt->config;
  CLI::App* cmd = app.add_subcommand(
      "simulate",
      "Simulate a team of robots with LiDARs in a procedural underground mine or indoor corridors, with exact "
      "ground truth. Writes <out>/<robot>/{poses.txt,poses_gt.txt,times.txt,sensor.yaml,velodyne/NNNNNN.bin} "
      "and <out>/ground_truth.yaml (T_world_robot of every robot).");
  cmd->add_option("--out,-o", opt->out, "Output directory (created)")->required();
  cmd->add_option("--world", opt->world, "World: mine (tunnels 3-10 m wide, junctions, galleries, a chamber) "
                                         "or corridors (long self-similar indoor corridors)")
      ->capture_default_str();
  cmd->add_option("--length", c.world.length_m, "Total tunnel length of the world (m), 50..50000")
      ->capture_default_str();
  cmd->add_option("--seed", c.seed, "Seed: same seed and options, identical output")->capture_default_str();
  cmd->add_option("--robots,-n", c.robots, "Number of robots (1..64)")->capture_default_str();
  cmd->add_option("--names", opt->names, "Comma-separated robot names (default robot1..robotN)");
  cmd->add_option("--sensors", opt->sensors,
                  "Comma-separated LiDAR per robot, cycled: vlp16 (16 beams +-15 deg), vlp16-hires (16 beams +-10 "
                  "deg), os1-64 (64 beams +-22.5 deg), os0-128 (128 beams +-45 deg)")
      ->capture_default_str();
  cmd->add_option("--platforms", opt->platforms,
                  "Comma-separated platform per robot, cycled: ground (legged, sensor ~0.5 m high, gentle roll/pitch) "
                  "or aerial (1-3 m high, roll/pitch up to ~17 deg)")
      ->capture_default_str();
  cmd->add_option("--keyframes,-k", c.keyframes, "Keyframes (scans) per robot")->capture_default_str();
  cmd->add_option("--keyframe-spacing", c.keyframe_spacing_m, "Path length between keyframes (m)")
      ->capture_default_str();
  cmd->add_option("--mode", opt->mode,
                  "How paths relate: overlap (consecutive robots share --overlap of their path), parallel (same "
                  "stretch of a wide main drift side by side: no shared point, same place seen), gallery (robot 1 "
                  "in the main drift, the others in side galleries looking in), disjoint (regions too far apart "
                  "to see the same wall)")
      ->capture_default_str();
  cmd->add_option("--overlap", c.overlap, "overlap mode: fraction of a robot's path shared with the next, [0, 1)")
      ->capture_default_str();
  cmd->add_flag("--opposite", c.opposite, "Every second robot drives its stretch backwards (~180 deg yaw difference)");
  cmd->add_option("--parallel-separation", c.parallel_separation_m, "parallel mode: lateral distance between robots (m)")
      ->capture_default_str();
  cmd->add_option("--standoff", c.gallery_standoff_m,
                  "gallery mode: how far before the main drift's wall the gallery robots stop (m)")
      ->capture_default_str();
  cmd->add_option("--separation", c.disjoint_separation_m,
                  "disjoint mode: minimum distance between regions (m); 0 = sum of the two largest max ranges + 10")
      ->capture_default_str();
  cmd->add_option("--drift", c.drift,
                  "Odometry drift written to poses.txt: translation error per metre (0.01 = 1%) and a heading "
                  "random walk of drift/2 rad per sqrt(m); poses_gt.txt and ground_truth.yaml stay exact")
      ->capture_default_str();
  cmd->add_option("--hres", c.hres_deg, "Horizontal (azimuth) resolution in deg; 0 = model default (0.4 for vlp16, "
                                        "360/1024 for the Ousters)")
      ->capture_default_str();
  cmd->add_option("--max-range", c.max_range_m, "Max range (m); 0 = model default (vlp16 100, os1 120, os0 50)")
      ->capture_default_str();
  cmd->add_option("--range-noise", c.range_noise_m, "Gaussian range noise sigma (m); -1 = default 0.015")
      ->capture_default_str();
  cmd->add_option("--dropout", c.dropout, "Probability a return is lost; -1 = default 0")->capture_default_str();
  cmd->add_option("--roughness", c.world.roughness, "Scale of the wall roughness (0 = smooth walls)")
      ->capture_default_str();
  cmd->add_option("--main-width", c.world.main_width_m, "Width of the mine's main drift (m); 0 = random in [6, 10]")
      ->capture_default_str();
  cmd->add_option("--main-turn", c.world.main_turn_deg,
                  "Max heading change between stretches of the mine's main drift (deg); 0 = a straight drift")
      ->capture_default_str();
  cmd->add_flag("--no-chamber", opt->no_chamber, "No large chamber (mine) / hall (corridors)");
  cmd->add_flag("--quiet,-q", opt->quiet, "Print nothing on success");
  cmd->callback([opt, &status] { status.exit_code = run_simulate(*opt); });
}

}  // namespace frame::cli
