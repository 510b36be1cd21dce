// Writing a simulation as sequence directories, reading its ground truth back, and the
// dense map clouds for scale benchmarks.
#include "core/io/atomic_file.hpp"
#include "sim/rng.hpp"
#include "sim/simulate.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <functional>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

namespace fs = std::filesystem;

namespace frame::sim {

namespace {

// Temp file in the same directory + rename: a reader never sees half a file. Not fsynced
// one by one (a simulation writes thousands of scans): write_simulation makes them durable
// together, with one syncfs, before it writes the ground truth that marks the run complete.
void write_atomic(const fs::path& path, const std::string& bytes) {
  const fs::path tmp = path.string() + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error("cannot write " + tmp.string());
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    f.close();
    if (!f) {
      std::error_code ignored;
      fs::remove(tmp, ignored);
      throw std::runtime_error("cannot write " + tmp.string());
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw std::runtime_error("cannot rename " + tmp.string() + " to " + path.string() + ": " + ec.message());
  }
}

// Everything written so far under `dir` reaches the disk (the whole file system's dirty
// data: one call instead of an fsync per scan).
void sync_file_system(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error("cannot open " + dir + ": " + std::strerror(errno));
  const int rc = ::syncfs(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) throw std::runtime_error("cannot sync " + dir + ": " + std::strerror(err));
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::string pose_line(const Pose& T) {
  std::string s;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) s += (r || c ? " " : "") + fmt(T.matrix()(r, c));
  return s + "\n";
}

std::string poses_text(const std::vector<Pose>& poses) {
  std::string s;
  for (const auto& T : poses) s += pose_line(T);
  return s;
}

std::string matrix_yaml(const Pose& T, const std::string& indent) {
  std::string s;
  for (int r = 0; r < 4; ++r) {
    s += indent + "- [";
    for (int c = 0; c < 4; ++c) s += (c ? ", " : "") + fmt(T.matrix()(r, c));
    s += "]\n";
  }
  return s;
}

std::string scan_bytes(const SimScan& scan) {
  std::string b(scan.points.size() * 16, '\0');
  char* p = b.data();
  for (size_t i = 0; i < scan.points.size(); ++i, p += 16) {
    const float v[4] = {scan.points[i].x(), scan.points[i].y(), scan.points[i].z(), scan.intensity[i]};
    std::memcpy(p, v, 16);
  }
  return b;
}

std::string sensor_yaml(const LidarModel& m) {
  std::ostringstream s;
  s << "# written by frame simulate\n"
    << "name: " << m.name << "\n"
    << "beams: " << m.beams << "\n"
    << "vfov_min_deg: " << fmt(m.vfov_min_deg) << "\n"
    << "vfov_max_deg: " << fmt(m.vfov_max_deg) << "\n"
    << "max_range_m: " << fmt(m.max_range_m) << "\n"
    << "horizontal_resolution_deg: " << fmt(m.hres_deg) << "\n"
    << "range_noise_m: " << fmt(m.range_noise_m) << "\n"
    << "# dropout: " << fmt(m.dropout) << "  (probability a return is lost)\n";
  return s.str();
}

std::string list_yaml(const std::vector<std::string>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + v[i];
  return s + "]";
}

std::string ground_truth_yaml(const SimOutput& sim) {
  const SimConfig& c = sim.config;
  const WorldConfig& w = sim.world.config;
  std::ostringstream s;
  s << "# Ground truth of `frame simulate`. T_world_robot maps a robot's map frame (that of\n"
    << "# its poses.txt) into the common world frame: p_world = T_world_robot * p_map.\n"
    << "# Between two robots: T_a_b = inverse(T_world_robot[a]) * T_world_robot[b].\n"
    << "seed: " << c.seed << "\n"
    << "world:\n"
    << "  type: " << world_type_name(w.type) << "\n"
    << "  length_m: " << fmt(w.length_m) << "\n"
    << "  generated_length_m: " << fmt(sim.world.total_length_m()) << "\n"
    << "  tunnels: " << sim.world.tunnels.size() << "\n"
    << "  junctions: " << sim.world.nodes.size() << "\n"
    << "  min_width_m: " << fmt(w.min_width_m) << "\n"
    << "  max_width_m: " << fmt(w.max_width_m) << "\n"
    << "  min_height_m: " << fmt(w.min_height_m) << "\n"
    << "  max_height_m: " << fmt(w.max_height_m) << "\n"
    << "  main_width_m: " << fmt(w.main_width_m) << "\n"
    << "  main_turn_deg: " << fmt(w.main_turn_deg) << "\n"
    << "  chamber: " << (w.chamber ? "true" : "false") << "\n"
    << "  roughness: " << fmt(w.roughness) << "\n"
    << "mode: " << path_mode_name(c.mode) << "\n"
    << "overlap: " << fmt(c.overlap) << "\n"
    << "opposite: " << (c.opposite ? "true" : "false") << "\n"
    << "keyframes: " << c.keyframes << "\n"
    << "keyframe_spacing_m: " << fmt(c.keyframe_spacing_m) << "\n"
    << "drift: " << fmt(c.drift) << "\n"
    << "robot_names: " << list_yaml([&] {
         std::vector<std::string> n;
         for (const auto& r : sim.robots) n.push_back(r.name);
         return n;
       }()) << "\n"
    << "robots:\n";
  for (const auto& r : sim.robots) {
    s << "  " << r.name << ":\n"
      << "    platform: " << platform_name(r.platform) << "\n"
      << "    sensor: " << r.lidar.name << "\n"
      << "    keyframes: " << r.poses_gt.size() << "\n"
      << "    T_world_robot:\n"
      << matrix_yaml(r.T_world_robot, "      ");
  }
  return s.str();
}

}  // namespace

void write_simulation(const SimOutput& sim, const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error("cannot create " + dir + ": " + ec.message());
  // The ground truth goes last: remove a stale one first so a crash never leaves it valid.
  fs::remove(fs::path(dir) / "ground_truth.yaml", ec);
  std::vector<std::pair<int, int>> jobs;
  for (size_t r = 0; r < sim.robots.size(); ++r) {
    const SimRobot& rb = sim.robots[r];
    const fs::path rdir = fs::path(dir) / rb.name;
    fs::remove_all(rdir / "velodyne", ec);  // stale scans of an earlier, longer run
    fs::create_directories(rdir / "velodyne", ec);
    if (ec) throw std::runtime_error("cannot create " + (rdir / "velodyne").string() + ": " + ec.message());
    write_atomic(rdir / "poses.txt", poses_text(rb.poses));
    write_atomic(rdir / "poses_gt.txt", poses_text(rb.poses_gt));
    std::string times;
    for (double t : rb.times) times += fmt(t) + "\n";
    write_atomic(rdir / "times.txt", times);
    write_atomic(rdir / "sensor.yaml", sensor_yaml(rb.lidar));
    for (size_t k = 0; k < rb.poses_gt.size(); ++k) jobs.emplace_back(static_cast<int>(r), static_cast<int>(k));
  }
  std::string error;
#pragma omp parallel for schedule(dynamic, 1)
  for (size_t j = 0; j < jobs.size(); ++j) {
    const auto [r, k] = jobs[j];
    const SimRobot& rb = sim.robots[r];
    char name[32];
    std::snprintf(name, sizeof name, "%06d.bin", k);
    try {
      const std::string bytes = static_cast<size_t>(k) < rb.scans.size()
                                    ? scan_bytes(rb.scans[k])
                                    : scan_bytes(render_robot_scan(sim, r, k, false));
      write_atomic(fs::path(dir) / rb.name / "velodyne" / name, bytes);
    } catch (const std::exception& e) {
#pragma omp critical(frame_sim_write_error)
      if (error.empty()) error = e.what();
    }
  }
  if (!error.empty()) throw std::runtime_error(error);
  // The ground truth marks a complete run, so it is written, durably, only once every scan
  // and pose file is on the disk: after a power loss a reader finds either no ground truth
  // or a whole run.
  sync_file_system(dir);
  write_file_atomic((fs::path(dir) / "ground_truth.yaml").string(), ground_truth_yaml(sim));
}

std::map<std::string, Pose> read_ground_truth(const std::string& dir) {
  const std::string path = (fs::path(dir) / "ground_truth.yaml").string();
  std::map<std::string, Pose> out;
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  if (!root["robots"] || !root["robots"].IsMap()) throw std::runtime_error(path + ": no robots map");
  for (const auto& kv : root["robots"]) {
    const auto name = kv.first.as<std::string>();
    const YAML::Node m = kv.second["T_world_robot"];
    if (!m || !m.IsSequence() || (m.size() != 3 && m.size() != 4))
      throw std::runtime_error(path + ": robot " + name + ": T_world_robot must be 3x4 or 4x4");
    Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
    for (size_t r = 0; r < m.size(); ++r) {
      if (!m[r].IsSequence() || m[r].size() != 4) throw std::runtime_error(path + ": robot " + name + ": bad row");
      for (size_t c = 0; c < 4; ++c) M(r, c) = m[r][c].as<double>();
    }
    Pose T = Pose::Identity();
    T.matrix() = M;
    out[name] = T;
  }
  return out;
}

namespace {

struct VoxelKeyHash {
  size_t operator()(const Eigen::Vector3i& v) const {
    return static_cast<size_t>(splitmix64((static_cast<uint64_t>(v.x()) * 73856093u) ^ (static_cast<uint64_t>(v.y()) * 19349663u) ^
                                          (static_cast<uint64_t>(v.z()) * 83492791u)));
  }
};

}  // namespace

Cloud robot_map_cloud(const SimOutput& sim, size_t r, double voxel_m) {
  const SimRobot& rb = sim.robots.at(r);
  std::unordered_map<Eigen::Vector3i, int, VoxelKeyHash> seen;
  Cloud out;
  const double inv = 1.0 / std::max(1e-3, voxel_m);
  for (size_t k = 0; k < rb.poses.size(); ++k) {
    const SimScan scan = k < rb.scans.size() ? rb.scans[k] : render_robot_scan(sim, r, k, true);
    const Eigen::Isometry3f T = rb.poses[k].cast<float>();
    for (const auto& p : scan.points) {
      const Eigen::Vector3f q = T * p;
      const Eigen::Vector3i key = (q.cast<double>() * inv).array().floor().cast<int>();
      if (seen.emplace(key, 0).second) out.push_back(q);
    }
  }
  return out;
}

namespace {

// A piece of wall to sample: tunnel t between axis parameters [u0, u1] (metres).
struct Patch {
  int tunnel;
  double u0, u1;
};

struct Profile {
  double r, c, bh;
  double floor_len, wall_len, roof_len;
  double perimeter() const { return floor_len + 2 * wall_len + roof_len; }
};

Profile profile_of(const Tunnel& t) {
  Profile p;
  p.r = 0.5 * t.width;
  if (t.arched) {
    p.c = std::max(t.height - p.r, 0.55 * t.height);
    p.bh = t.height - p.c;
    const double a = p.r, b = p.bh;  // Ramanujan: half an ellipse
    p.roof_len = 0.5 * M_PI * (3 * (a + b) - std::sqrt((3 * a + b) * (a + 3 * b)));
  } else {
    p.c = t.height;
    p.bh = 0;
    p.roof_len = t.width;
  }
  p.floor_len = t.width;
  p.wall_len = p.c;
  return p;
}

// One point on the rough wall of the patch, or false when the draw lands where the wall
// does not exist (inside a junction) and must be redrawn.
bool sample_patch(const SimWorld& w, const Patch& pa, uint64_t h, Eigen::Vector3d* out) {
  const Tunnel& t = w.tunnels[pa.tunnel];
  const Profile pr = profile_of(t);
  const double u = pa.u0 + (pa.u1 - pa.u0) * unit_from_hash(h);
  double q = pr.perimeter() * unit_from_hash(splitmix64(h + 1));
  double d, v;
  Eigen::Vector2d n_in;  // inward normal in (lateral, up)
  if (q < pr.floor_len) {
    d = q - pr.r, v = 0, n_in = {0, 1};
  } else if ((q -= pr.floor_len) < 2 * pr.wall_len) {
    const double side = q < pr.wall_len ? -1.0 : 1.0;
    d = side * pr.r, v = std::fmod(q, pr.wall_len), n_in = {-side, 0};
  } else {
    q -= 2 * pr.wall_len;
    if (t.arched) {
      const double th = M_PI * q / pr.roof_len;
      d = pr.r * std::cos(th), v = pr.c + pr.bh * std::sin(th);
      n_in = -Eigen::Vector2d(std::cos(th) / pr.r, std::sin(th) / pr.bh).normalized();
    } else {
      d = q - pr.r, v = pr.c, n_in = {0, -1};
    }
  }
  const Eigen::Vector2d left(-t.dir2.y(), t.dir2.x());
  const double frac = t.len2d > 0 ? u / t.len2d : 0.0;
  const Eigen::Vector3d base(t.a.x() + u * t.dir2.x() + d * left.x(), t.a.y() + u * t.dir2.y() + d * left.y(),
                             t.a.z() + frac * (t.b.z() - t.a.z()) + v);
  const Eigen::Vector3d n(n_in.x() * left.x(), n_in.x() * left.y(), n_in.y());
  // Newton along the inward normal onto the zero set of the rough clearance.
  double delta = 0;
  for (int it = 0; it < 5; ++it) {
    const double f = clearance(w, base + delta * n);
    if (std::abs(f) < 0.005) break;
    delta -= f;
    if (std::abs(delta) > w.noise_bound + 0.1) return false;
  }
  const Eigen::Vector3d p = base + delta * n;
  if (std::abs(clearance(w, p)) > 0.03) return false;
  *out = p;
  return true;
}

Cloud sample_patches(const SimWorld& w, const std::vector<Patch>& patches, size_t n, uint64_t seed,
                     const std::function<bool(const Eigen::Vector3d&)>& keep) {
  std::vector<double> cum;
  double total = 0;
  for (const auto& pa : patches) {
    total += profile_of(w.tunnels[pa.tunnel]).perimeter() * (pa.u1 - pa.u0);
    cum.push_back(total);
  }
  Cloud out(n, Eigen::Vector3f::Zero());
  if (patches.empty() || total <= 0) return {};
#pragma omp parallel for schedule(static)
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    for (uint64_t attempt = 0; attempt < 64; ++attempt) {
      const uint64_t h = hash3(seed, i, attempt);
      const double x = total * unit_from_hash(h);
      const size_t j = std::min(patches.size() - 1, static_cast<size_t>(std::upper_bound(cum.begin(), cum.end(), x) - cum.begin()));
      if (sample_patch(w, patches[j], splitmix64(h ^ 0x51u), &p) && (!keep || keep(p))) break;
    }
    out[i] = p.cast<float>();
  }
  return out;
}

}  // namespace

Cloud sample_world_surface(const SimWorld& world, size_t n_points, uint64_t seed) {
  std::vector<Patch> patches;
  for (size_t t = 0; t < world.tunnels.size(); ++t) patches.push_back({static_cast<int>(t), 0.0, world.tunnels[t].len2d});
  return sample_patches(world, patches, n_points, seed, {});
}

Cloud sample_robot_map(const SimOutput& sim, size_t r, size_t n_points, double radius_m, uint64_t seed) {
  const SimWorld& w = sim.world;
  const SimRobot& rb = sim.robots.at(r);
  std::vector<Eigen::Vector3d> traj;
  for (size_t k = 0; k < rb.poses_gt.size(); ++k) traj.push_back(rb.T_world_sensor(k).translation());
  // The stretch of every tunnel that lies within the radius of the trajectory.
  std::vector<Patch> patches;
  for (size_t ti = 0; ti < w.tunnels.size(); ++ti) {
    const Tunnel& t = w.tunnels[ti];
    double u0 = 1e18, u1 = -1e18;
    for (const auto& p : traj) {
      const Eigen::Vector2d rel = p.head<2>() - t.a.head<2>();
      const double along = rel.dot(t.dir2);
      const double across = std::abs(rel.x() * t.dir2.y() - rel.y() * t.dir2.x());
      if (across > radius_m + 0.5 * t.width) continue;
      const double reach = std::sqrt(std::max(0.0, (radius_m + 0.5 * t.width) * (radius_m + 0.5 * t.width) - across * across));
      u0 = std::min(u0, along - reach), u1 = std::max(u1, along + reach);
    }
    u0 = std::max(u0, 0.0), u1 = std::min(u1, t.len2d);
    if (u1 > u0) patches.push_back({static_cast<int>(ti), u0, u1});
  }
  // Trajectory points hashed by cells of the radius: a point is near when one of the 27
  // cells around it holds a trajectory point within the radius.
  const double r2 = radius_m * radius_m, inv_cell = 1.0 / std::max(radius_m, 1e-3);
  std::unordered_map<Eigen::Vector3i, std::vector<Eigen::Vector3d>, VoxelKeyHash> cells;
  auto cell_of = [&](const Eigen::Vector3d& p) { return Eigen::Vector3i((p * inv_cell).array().floor().cast<int>()); };
  for (const auto& q : traj) cells[cell_of(q)].push_back(q);
  auto near = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3i c = cell_of(p);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = cells.find(c + Eigen::Vector3i(dx, dy, dz));
          if (it == cells.end()) continue;
          for (const auto& q : it->second)
            if ((p - q).squaredNorm() <= r2) return true;
        }
    return false;
  };
  Cloud world_pts = sample_patches(w, patches, n_points, seed, near);
  const Eigen::Isometry3f inv = rb.T_world_robot.inverse().cast<float>();
  for (auto& p : world_pts) p = inv * p;
  return world_pts;
}

}  // namespace frame::sim
