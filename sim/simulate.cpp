#include "sim/simulate.hpp"

#include "sim/paths.hpp"
#include "sim/rng.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace frame::sim {

namespace {
constexpr double kTrim = 3.0;  // keep keyframes off the very ends of a centre line
}

Platform parse_platform(const std::string& name) {
  if (name == "ground" || name == "legged") return Platform::Ground;
  if (name == "aerial" || name == "drone") return Platform::Aerial;
  throw std::invalid_argument("unknown platform '" + name + "' (expected ground or aerial)");
}
std::string platform_name(Platform p) { return p == Platform::Ground ? "ground" : "aerial"; }

PathMode parse_path_mode(const std::string& name) {
  if (name == "overlap") return PathMode::Overlap;
  if (name == "parallel") return PathMode::Parallel;
  if (name == "gallery") return PathMode::Gallery;
  if (name == "disjoint") return PathMode::Disjoint;
  throw std::invalid_argument("unknown mode '" + name + "' (expected overlap, parallel, gallery or disjoint)");
}
std::string path_mode_name(PathMode m) {
  switch (m) {
    case PathMode::Overlap: return "overlap";
    case PathMode::Parallel: return "parallel";
    case PathMode::Gallery: return "gallery";
    case PathMode::Disjoint: return "disjoint";
  }
  return "overlap";
}

void validate(const SimConfig& c) {
  auto fail = [](const std::string& m) { throw std::invalid_argument(m); };
  if (c.robots < 1 || c.robots > 64) fail("robots must be between 1 and 64");
  if (c.keyframes < 2) fail("keyframes must be at least 2");
  if (!(c.keyframe_spacing_m > 0.05 && c.keyframe_spacing_m <= 50)) fail("keyframe spacing must be in (0.05, 50] m");
  if (!(c.overlap >= 0 && c.overlap < 1)) fail("overlap must be in [0, 1)");
  if (c.sensors.empty()) fail("at least one sensor is needed");
  if (c.platforms.empty()) fail("at least one platform is needed");
  for (const auto& s : c.sensors) lidar_model(s);
  for (const auto& p : c.platforms) parse_platform(p);
  if (!c.names.empty()) {
    if (static_cast<int>(c.names.size()) != c.robots) fail("names: need exactly one name per robot");
    for (size_t i = 0; i < c.names.size(); ++i) {
      const auto& n = c.names[i];
      if (n.empty() || n.find_first_of("/\\: \t") != std::string::npos || n == "." || n == "..")
        fail("robot name '" + n + "' is not a plain directory name");
      for (size_t j = 0; j < i; ++j)
        if (c.names[j] == n) fail("robot name '" + n + "' is used twice");
    }
  }
  if (c.drift < 0 || c.drift > 0.5) fail("drift must be in [0, 0.5]");
  if (c.hres_deg < 0 || c.hres_deg > 45) fail("hres must be in (0, 45] deg (0 = model default)");
  if (c.max_range_m < 0) fail("max range must be positive (0 = model default)");
  if (c.dropout >= 1) fail("dropout must be below 1");
  if (c.range_noise_m > 1) fail("range noise above 1 m makes no sense");
  if (c.parallel_separation_m <= 0 || c.gallery_standoff_m <= 0) fail("separations must be positive");
  if (!(c.world.main_turn_deg >= 0 && c.world.main_turn_deg <= 90)) fail("main-drift turn must be in [0, 90] deg");
  if (c.world.roughness < 0 || c.world.roughness > 5) fail("roughness must be in [0, 5]");
  if (c.world.main_width_m < 0 || c.world.main_width_m > 30) fail("main width must be in (0, 30] m (0 = random)");
  if (!(c.world.length_m >= 50 && c.world.length_m <= 50000)) fail("world length must be in [50, 50000] m");
  if (!(c.world.min_width_m > 0 && c.world.min_width_m <= c.world.max_width_m))
    fail("tunnel widths: need 0 < min <= max");
  if (!(c.world.min_height_m > 0 && c.world.min_height_m <= c.world.max_height_m))
    fail("tunnel heights: need 0 < min <= max");
}

SimConfig scenario_config(const std::string& name, uint64_t seed, int keyframes) {
  SimConfig c;
  c.seed = seed;
  c.keyframes = keyframes;
  c.robots = 2;
  c.sensors = {"vlp16"};
  c.platforms = {"ground"};
  c.world.length_m = 1500;
  if (name == "overlap") {
    c.overlap = 0.4;
  } else if (name == "opposite") {
    c.mode = PathMode::Parallel;
    c.opposite = true;
    c.parallel_separation_m = 0.5;
    c.world.main_turn_deg = 0;
  } else if (name == "parallel") {
    c.mode = PathMode::Parallel;
    c.parallel_separation_m = 4.0;
  } else if (name == "gallery") {
    c.mode = PathMode::Gallery;
  } else if (name == "team4") {
    c.robots = 4;
    c.overlap = 0.4;
    c.sensors = {"vlp16", "vlp16-hires", "os1-64", "vlp16"};
    c.platforms = {"ground", "aerial"};
  } else if (name == "disjoint") {
    c.mode = PathMode::Disjoint;
    c.max_range_m = 40;
    c.world.length_m = 3000;
  } else {
    throw std::invalid_argument("unknown scenario '" + name +
                                "' (overlap, opposite, parallel, gallery, team4, disjoint)");
  }
  return c;
}

namespace {

// Where robot i drives: a stretch of a centre line.
struct Plan {
  CentreLine line;
  double s_begin = kTrim;
  bool reverse = false;
  double offset = 0.0;
  double wobble = 0.3;
};

LidarModel robot_lidar(const SimConfig& c, int i) {
  LidarModel m = lidar_model(c.sensors[i % c.sensors.size()]);
  if (c.hres_deg > 0) m.hres_deg = c.hres_deg;
  if (c.max_range_m > 0) m.max_range_m = c.max_range_m;
  if (c.range_noise_m >= 0) m.range_noise_m = c.range_noise_m;
  if (c.dropout >= 0) m.dropout = c.dropout;
  return m;
}

// A centre line of at least `need` metres from the route walker (asks for more when the
// smoothing cut too much).
CentreLine line_of_length(const SimWorld& w, int start, double need, Rng& rng, const std::function<bool(int)>& allowed,
                          const Route* prefix, Route* route_out = nullptr) {
  double ask = need * 1.15 + 20;
  for (int tries = 0; tries < 6; ++tries, ask *= 1.5) {
    Route r = explore_route(w, start, ask, rng, allowed, prefix);
    CentreLine line = centre_line(w, r);
    if (line.length() >= need) {
      if (route_out) *route_out = r;
      return line;
    }
    if (r.length < ask * 0.99) break;  // the walker is stuck: no amount of asking helps
  }
  throw std::runtime_error("the world is too small for the requested paths; increase --length or reduce --keyframes");
}

Route main_drift_route(const SimWorld& w) {
  Route r;
  const auto& md = w.main_drift;
  if (md.empty()) return r;
  r.nodes.push_back(md[0]);
  for (size_t i = 1; i < md.size(); ++i) {
    for (int t : w.nodes[md[i - 1]].tunnels) {
      const Tunnel& tt = w.tunnels[t];
      if ((tt.node_a == md[i - 1] && tt.node_b == md[i]) || (tt.node_b == md[i - 1] && tt.node_a == md[i])) {
        r.nodes.push_back(md[i]);
        r.tunnels.push_back(t);
        r.length += tt.length();
        break;
      }
    }
  }
  return r;
}

std::vector<Plan> plan_overlap(const SimOutput& s, Rng& rng) {
  const SimConfig& c = s.config;
  const double P = (c.keyframes - 1) * c.keyframe_spacing_m;
  const double step = (1.0 - c.overlap) * P;
  const double need = 2 * kTrim + P + (c.robots - 1) * step;
  const CentreLine line = line_of_length(s.world, 0, need, rng, {}, nullptr);
  std::vector<Plan> plans(c.robots);
  for (int i = 0; i < c.robots; ++i) {
    plans[i].line = line;
    plans[i].s_begin = kTrim + i * step;
    plans[i].reverse = c.opposite && (i % 2 == 1);
  }
  return plans;
}

std::vector<Plan> plan_parallel(const SimOutput& s, Rng& rng) {
  const SimConfig& c = s.config;
  const double P = (c.keyframes - 1) * c.keyframe_spacing_m;
  const Route prefix = main_drift_route(s.world);
  const CentreLine line = line_of_length(s.world, 0, 2 * kTrim + P, rng, {}, &prefix);
  std::vector<Plan> plans(c.robots);
  for (int i = 0; i < c.robots; ++i) {
    plans[i].line = line;
    plans[i].offset = (i - 0.5 * (c.robots - 1)) * c.parallel_separation_m;
    plans[i].wobble = 0.03;
    plans[i].reverse = c.opposite && (i % 2 == 1);
  }
  return plans;
}

// Total tunnel length reachable from `first` (entered from `junction`) without passing the junction.
double gallery_extent(const SimWorld& w, int junction, int first) {
  std::vector<bool> seen(w.tunnels.size(), false);
  std::vector<int> stack{first};
  seen[first] = true;
  double sum = 0;
  while (!stack.empty()) {
    const int t = stack.back();
    stack.pop_back();
    sum += w.tunnels[t].length();
    for (int n : {w.tunnels[t].node_a, w.tunnels[t].node_b}) {
      if (n == junction) continue;
      for (int u : w.nodes[n].tunnels)
        if (!seen[u]) seen[u] = true, stack.push_back(u);
    }
  }
  return sum;
}

std::vector<Plan> plan_gallery(const SimOutput& s, Rng& rng) {
  const SimConfig& c = s.config;
  const SimWorld& w = s.world;
  const double P = (c.keyframes - 1) * c.keyframe_spacing_m;
  const Route prefix = main_drift_route(w);
  Route route0;
  std::vector<Plan> plans(c.robots);
  plans[0].line = line_of_length(w, 0, 2 * kTrim + P, rng, {}, &prefix, &route0);
  plans[0].wobble = 0.05;
  // Junctions on the first robot's route with a gallery leaving them that it does not take;
  // its stretch is then centred on the junction with the longest gallery.
  std::vector<bool> on_route(w.tunnels.size(), false);
  for (int t : route0.tunnels) on_route[t] = true;
  struct Option { int junction, gallery; double extent, along; };
  std::vector<Option> options;
  std::vector<bool> used_node(w.nodes.size(), false);
  const CentreLine& line0 = plans[0].line;
  for (size_t i = 1; i + 1 < route0.nodes.size(); ++i) {
    const int j = route0.nodes[i];
    if (used_node[j]) continue;
    used_node[j] = true;
    // Arc position of the junction on the smoothed line: its nearest sample.
    double along = 0, best = 1e18;
    for (size_t k = 0; k < line0.pos.size(); ++k) {
      const double d = (line0.pos[k] - w.nodes[j].pos).head<2>().squaredNorm();
      if (d < best) best = d, along = line0.s[k];
    }
    for (int t : w.nodes[j].tunnels)
      if (!on_route[t] && !w.tunnels[t].chamber) options.push_back({j, t, gallery_extent(w, j, t), along});
  }
  std::stable_sort(options.begin(), options.end(), [](const Option& a, const Option& b) { return a.extent > b.extent; });
  std::vector<Option> chosen;
  for (const auto& o : options) {
    if (chosen.empty()) {
      if (o.along < kTrim + 5 || o.along + 5 > line0.length()) continue;
      chosen.push_back(o);
      plans[0].s_begin = std::clamp(o.along - 0.5 * P, kTrim, std::max(kTrim, line0.length() - P - 1.0));
      continue;
    }
    bool dup = false;
    for (const auto& ch : chosen) dup = dup || ch.junction == o.junction;
    if (!dup && o.along > plans[0].s_begin + 5 && o.along < plans[0].s_begin + P - 5) chosen.push_back(o);
  }
  if (static_cast<int>(chosen.size()) < c.robots - 1)
    throw std::runtime_error("gallery mode: only " + std::to_string(chosen.size()) +
                             " side galleries along the first robot's path; use fewer robots, more keyframes or another seed");
  for (int i = 1; i < c.robots; ++i) {
    const Option& o = chosen[i - 1];
    const Eigen::Vector3d J = w.nodes[o.junction].pos;
    double main_half = 0;
    for (int t : w.nodes[o.junction].tunnels)
      if (on_route[t]) main_half = std::max(main_half, 0.5 * w.tunnels[t].width);
    const double stop = main_half + c.gallery_standoff_m;
    // Walk out of the gallery, never back through the junction, then drive it inwards.
    Route pre;
    const Tunnel& g = w.tunnels[o.gallery];
    pre.nodes = {o.junction, g.node_a == o.junction ? g.node_b : g.node_a};
    pre.tunnels = {o.gallery};
    pre.length = g.length();
    auto allowed = [&](int t) { return w.tunnels[t].node_a != o.junction && w.tunnels[t].node_b != o.junction; };
    Route out = explore_route(w, o.junction, P + stop + 40, rng, allowed, &pre);
    std::reverse(out.nodes.begin(), out.nodes.end());
    std::reverse(out.tunnels.begin(), out.tunnels.end());
    CentreLine line = centre_line(w, out);
    double s_end = -1;
    for (size_t k = line.pos.size(); k-- > 0;)
      if ((line.pos[k] - J).head<2>().norm() >= stop) {
        s_end = line.s[k];
        break;
      }
    if (s_end - P < 0)
      throw std::runtime_error("gallery mode: a side gallery is too short for " + std::to_string(c.keyframes) +
                               " keyframes; use fewer keyframes or another seed");
    plans[i].line = std::move(line);
    plans[i].s_begin = s_end - P;
    plans[i].wobble = 0.05;
  }
  return plans;
}

std::vector<Plan> plan_disjoint(const SimOutput& s, Rng& rng) {
  const SimConfig& c = s.config;
  const SimWorld& w = s.world;
  const double P = (c.keyframes - 1) * c.keyframe_spacing_m;
  double sep = c.disjoint_separation_m;
  if (sep <= 0) {
    std::vector<double> ranges;
    for (int i = 0; i < c.robots; ++i) ranges.push_back(robot_lidar(c, i).max_range_m);
    std::sort(ranges.rbegin(), ranges.rend());
    sep = ranges[0] + (ranges.size() > 1 ? ranges[1] : 0.0) + 10.0;
  }
  // Seeds far apart (farthest-point sampling over the nodes).
  std::vector<int> seeds{0};
  while (static_cast<int>(seeds.size()) < c.robots) {
    int best = 0;
    double best_d = -1;
    for (size_t n = 0; n < w.nodes.size(); ++n) {
      double d = 1e18;
      for (int sd : seeds) d = std::min(d, (w.nodes[n].pos - w.nodes[sd].pos).head<2>().norm());
      if (d > best_d) best_d = d, best = static_cast<int>(n);
    }
    seeds.push_back(best);
  }
  auto dist_to_node = [&](int t, int n) { return point_tunnel_distance(w, t, w.nodes[n].pos.head<2>()); };
  std::vector<int> claimed;
  std::vector<Plan> plans(c.robots);
  for (int i = 0; i < c.robots; ++i) {
    // A tunnel is robot i's when it is far from what earlier robots drive and nearer to
    // robot i's seed than to the seeds still to come.
    std::vector<bool> ok(w.tunnels.size(), true);
    for (size_t t = 0; t < w.tunnels.size(); ++t) {
      for (int u : claimed)
        if (tunnel_tunnel_distance(w, static_cast<int>(t), u) < sep) {
          ok[t] = false;
          break;
        }
      for (int j = i + 1; ok[t] && j < c.robots; ++j)
        if (dist_to_node(static_cast<int>(t), seeds[j]) < dist_to_node(static_cast<int>(t), seeds[i])) ok[t] = false;
    }
    int start = -1;
    double best = 1e18;
    for (size_t n = 0; n < w.nodes.size(); ++n) {
      bool any = false;
      for (int t : w.nodes[n].tunnels) any = any || ok[t];
      const double d = (w.nodes[n].pos - w.nodes[seeds[i]].pos).head<2>().norm();
      if (any && d < best) best = d, start = static_cast<int>(n);
    }
    if (start < 0)
      throw std::runtime_error("disjoint mode: no room for robot " + std::to_string(i + 1) + " at " +
                               std::to_string(static_cast<int>(sep)) +
                               " m from the others; increase --length, or lower --max-range / --separation");
    Route r;
    plans[i].line = line_of_length(w, start, 2 * kTrim + P, rng, [&](int t) { return ok[t]; }, nullptr, &r);
    claimed.insert(claimed.end(), r.tunnels.begin(), r.tunnels.end());
  }
  return plans;
}

// Odometry drift in the map frame: a heading random walk and a translation error that
// grow with the distance travelled; roll and pitch stay gravity-aligned as in LIO.
std::vector<Pose> apply_drift(const std::vector<Pose>& gt, double drift, uint64_t seed) {
  if (drift <= 0) return gt;
  Rng rng(seed);
  std::vector<Pose> out(gt.size());
  out[0] = gt[0];
  double yaw = 0;
  Eigen::Vector3d p = gt[0].translation();
  for (size_t k = 1; k < gt.size(); ++k) {
    const Eigen::Vector3d d = gt[k].translation() - gt[k - 1].translation();
    const double dist = d.norm();
    yaw += 0.5 * drift * std::sqrt(dist) * rng.gaussian();
    const Eigen::Vector3d noise(rng.gaussian(), rng.gaussian(), 0.3 * rng.gaussian());
    p += Rz(yaw) * d + drift * dist * noise;
    out[k].linear() = Rz(yaw) * gt[k].linear();
    out[k].translation() = p;
  }
  return out;
}

}  // namespace

SimOutput plan_simulation(const SimConfig& config) {
  validate(config);
  SimOutput out;
  out.config = config;
  const double P = (config.keyframes - 1) * config.keyframe_spacing_m;
  WorldConfig wc = config.world;
  wc.seed = config.seed;
  if (config.mode == PathMode::Parallel && wc.main_width_m <= 0) {
    // Wide enough for everyone side by side, with a metre to the walls.
    const double need = (config.robots - 1) * config.parallel_separation_m + 2 * 1.5;
    wc.main_width_m = std::max(std::min(8.0, wc.max_width_m), need);
  }
  if ((config.mode == PathMode::Parallel || config.mode == PathMode::Gallery) && wc.main_length_m <= 0)
    wc.main_length_m = std::max(wc.length_m / 3.0, P + 40.0);
  out.world = make_world(wc);

  Rng rng(hash_combine(config.seed, 2));
  std::vector<Plan> plans;
  switch (config.mode) {
    case PathMode::Overlap: plans = plan_overlap(out, rng); break;
    case PathMode::Parallel: plans = plan_parallel(out, rng); break;
    case PathMode::Gallery: plans = plan_gallery(out, rng); break;
    case PathMode::Disjoint: plans = plan_disjoint(out, rng); break;
  }

  for (int i = 0; i < config.robots; ++i) {
    SimRobot r;
    r.name = config.names.empty() ? "robot" + std::to_string(i + 1) : config.names[i];
    r.platform = parse_platform(config.platforms[i % config.platforms.size()]);
    r.lidar = robot_lidar(config, i);
    r.noise_seed = hash_combine(config.seed, 1000 + i);
    PlatformMotion m;
    m.aerial = r.platform == Platform::Aerial;
    m.lateral_offset = plans[i].offset;
    m.wobble = plans[i].wobble;
    Rng prng(hash_combine(config.seed, 100 + i));
    const std::vector<Pose> world_poses = keyframe_poses(plans[i].line, plans[i].s_begin, config.keyframes,
                                                         config.keyframe_spacing_m, plans[i].reverse, m, prng);
    // The robot's map frame: its first pose's position and heading, gravity-aligned.
    r.T_world_robot = leveled_frame(world_poses[0]);
    const Pose inv = r.T_world_robot.inverse();
    for (const auto& T : world_poses) r.poses_gt.push_back(inv * T);
    r.poses = apply_drift(r.poses_gt, config.drift, hash_combine(config.seed, 2000 + i));
    const double speed = m.aerial ? 1.0 : 0.6;  // m/s
    for (int k = 0; k < config.keyframes; ++k) r.times.push_back(k * config.keyframe_spacing_m / speed);
    out.robots.push_back(std::move(r));
  }
  return out;
}

SimScan render_robot_scan(const SimOutput& sim, size_t r, size_t k, bool parallel) {
  const SimRobot& rb = sim.robots.at(r);
  return render_scan(sim.world, rb.lidar, rb.T_world_sensor(k), hash_combine(rb.noise_seed, k), parallel);
}

void render_all_scans(SimOutput& sim) {
  std::vector<std::pair<int, int>> jobs;
  for (size_t r = 0; r < sim.robots.size(); ++r) {
    sim.robots[r].scans.assign(sim.robots[r].poses_gt.size(), {});
    for (size_t k = 0; k < sim.robots[r].poses_gt.size(); ++k) jobs.emplace_back(static_cast<int>(r), static_cast<int>(k));
  }
#pragma omp parallel for schedule(dynamic, 1)
  for (size_t j = 0; j < jobs.size(); ++j)
    sim.robots[jobs[j].first].scans[jobs[j].second] = render_robot_scan(sim, jobs[j].first, jobs[j].second, false);
}

SimOutput simulate(const SimConfig& config) {
  SimOutput out = plan_simulation(config);
  render_all_scans(out);
  return out;
}

Pose ground_truth_between(const SimOutput& sim, size_t a, size_t b) {
  return sim.robots.at(a).T_world_robot.inverse() * sim.robots.at(b).T_world_robot;
}

double trajectory_distance(const SimOutput& sim, size_t a, size_t b) {
  double best = 1e18;
  const SimRobot &ra = sim.robots.at(a), &rb = sim.robots.at(b);
  for (size_t i = 0; i < ra.poses_gt.size(); ++i)
    for (size_t j = 0; j < rb.poses_gt.size(); ++j)
      best = std::min(best, (ra.T_world_sensor(i).translation() - rb.T_world_sensor(j).translation()).norm());
  return best;
}

}  // namespace frame::sim
