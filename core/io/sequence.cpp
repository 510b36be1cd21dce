#include "core/io/sequence.hpp"

#include "core/io/pcl_cloud_io.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <unistd.h>
#include <fcntl.h>

namespace fs = std::filesystem;

namespace frame {

namespace {

std::string at(const std::string& file, size_t line) { return file + ":" + std::to_string(line) + ": "; }

// Rows of R must be orthonormal within float-text precision; anything else is not a pose.
bool is_rotation(const Eigen::Matrix3d& R) {
  return (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-3 && R.determinant() > 0.0;
}

std::vector<double> numbers(const std::string& line, bool* ok) {
  std::istringstream in(line);
  std::vector<double> v;
  std::string tok;
  *ok = true;
  while (in >> tok) {
    char* end = nullptr;
    const double x = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0' || !std::isfinite(x)) *ok = false;
    v.push_back(x);
  }
  return v;
}

Pose pose_from12(const std::vector<double>& v, size_t offset) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = v[offset + 4 * r + c];
  Pose T;
  T.matrix() = M;
  return T;
}

// Calls f(line_number, numbers) for every non-blank line of a text file of numbers;
// a token that is not a number is an error naming the file and the line.
template <class F>
void for_each_number_line(std::ifstream& in, const std::string& file, F&& f) {
  std::string line;
  size_t n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    bool ok = false;
    const auto v = numbers(line, &ok);
    if (!ok) throw InputError(at(file, n) + "not a number in \"" + line.substr(0, 60) + "\"");
    f(n, v);
  }
}

std::vector<Pose> read_poses(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file + ": cannot open (a sequence needs poses.txt)");
  std::vector<Pose> poses;
  for_each_number_line(in, file, [&](size_t n, const std::vector<double>& v) {
    if (v.size() != 12) throw InputError(at(file, n) + "expected 12 numbers (3x4 row-major pose), got " + std::to_string(v.size()));
    const Pose T = pose_from12(v, 0);
    if (!is_rotation(T.linear())) throw InputError(at(file, n) + "the 3x3 part is not a rotation matrix");
    poses.push_back(T);
  });
  if (poses.empty()) throw InputError(file + ": no poses");
  return poses;
}

std::optional<Pose> read_calib_tr(const std::string& file) {
  std::ifstream in(file);
  if (!in) return std::nullopt;
  std::string line;
  size_t n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.rfind("Tr:", 0) != 0) continue;
    bool ok = false;
    const auto v = numbers(line.substr(3), &ok);
    if (!ok || v.size() != 12) throw InputError(at(file, n) + "Tr: needs 12 numbers");
    const Pose T = pose_from12(v, 0);
    if (!is_rotation(T.linear())) throw InputError(at(file, n) + "Tr: the 3x3 part is not a rotation matrix");
    return T;
  }
  throw InputError(file + ": no \"Tr:\" line");
}

std::vector<double> read_times(const std::string& file, size_t expected) {
  std::ifstream in(file);
  std::vector<double> t;
  for_each_number_line(in, file, [&](size_t n, const std::vector<double>& v) {
    if (v.size() != 1) throw InputError(at(file, n) + "expected one time in seconds");
    t.push_back(v[0]);
  });
  if (t.size() != expected)
    throw InputError(file + ": " + std::to_string(t.size()) + " times for " + std::to_string(expected) + " poses");
  return t;
}

SensorInfo read_sensor_yaml(const std::string& file) {
  SensorInfo s;
  s.estimated = false;
  try {
    const YAML::Node y = YAML::LoadFile(file);
    if (!y.IsMap()) throw InputError(file + ": expected a map of sensor keys");
    for (const auto& kv : y) {
      const std::string key = kv.first.as<std::string>();
      if (key == "beams") s.beams = kv.second.as<int>();
      else if (key == "vfov_min_deg") s.vfov_min_deg = kv.second.as<double>();
      else if (key == "vfov_max_deg") s.vfov_max_deg = kv.second.as<double>();
      else if (key == "max_range_m") s.max_range_m = kv.second.as<double>();
      else if (key == "name" || key == "horizontal_resolution_deg" || key == "range_noise_m") continue;
      else throw InputError(file + ": unknown key \"" + key + "\" (known: beams, vfov_min_deg, vfov_max_deg, max_range_m, name)");
    }
  } catch (const YAML::Exception& e) {
    throw InputError(file + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  if (s.beams < 0 || s.vfov_min_deg >= s.vfov_max_deg || s.max_range_m <= 0)
    throw InputError(file + ": inconsistent sensor (beams >= 0, vfov_min_deg < vfov_max_deg, max_range_m > 0)");
  return s;
}

std::string scan_name(size_t k) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06zu", k);
  return buf;
}

}  // namespace

std::optional<Pose> parse_pose_line(const std::string& line) {
  bool ok = false;
  const auto v = numbers(line, &ok);
  if (!ok || v.size() != 12) return std::nullopt;
  const Pose T = pose_from12(v, 0);
  if (!is_rotation(T.linear())) return std::nullopt;
  return T;
}

std::string format_pose_line(const Pose& T) {
  std::ostringstream out;
  out << std::setprecision(9);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) out << (r || c ? " " : "") << T.matrix()(r, c);
  return out.str();
}

Sequence open_sequence(const std::string& dir) {
  if (!fs::is_directory(dir)) throw InputError(dir + ": not a directory (expected a sequence directory with poses.txt)");
  Sequence seq;
  seq.dir = dir;
  seq.poses = read_poses(dir + "/poses.txt");
  if (const auto Tr = read_calib_tr(dir + "/calib.txt")) {
    // KITTI poses are of the left camera: T_velo = Tr^-1 * P * Tr.
    for (auto& P : seq.poses) P = Tr->inverse() * P * *Tr;
  }
  if (fs::exists(dir + "/times.txt")) seq.times = read_times(dir + "/times.txt", seq.poses.size());
  if (fs::exists(dir + "/sensor.yaml")) {
    seq.sensor = read_sensor_yaml(dir + "/sensor.yaml");
    seq.has_sensor_yaml = true;
  }

  // Scans: velodyne/*.bin first, else scans/*.pcd, else scans/*.ply.
  const std::pair<std::string, ScanFormat> layouts[] = {
      {"/velodyne/%s.bin", ScanFormat::KittiBin}, {"/scans/%s.pcd", ScanFormat::Pcd}, {"/scans/%s.ply", ScanFormat::Ply}};
  auto path_of = [&](const std::string& pattern, size_t k) {
    const std::string name = scan_name(k);
    std::string p = dir + pattern;
    p.replace(p.find("%s"), 2, name);
    return p;
  };
  for (const auto& [pattern, format] : layouts) {
    if (!fs::exists(path_of(pattern, 0))) continue;
    seq.format = format;
    for (size_t k = 0; k < seq.poses.size(); ++k) {
      const std::string p = path_of(pattern, k);
      if (!fs::exists(p))
        throw InputError(p + ": missing (poses.txt line " + std::to_string(k + 1) + " has no scan)");
      seq.scans.push_back(p);
    }
    return seq;
  }
  throw InputError(dir + ": no scans (expected velodyne/000000.bin, scans/000000.pcd or scans/000000.ply)");
}

Cloud load_cloud(const std::string& path) {
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".pcd") return read_pcl_cloud(path, false);
  if (ext == ".ply") return read_pcl_cloud(path, true);
  if (ext != ".bin") throw InputError(path + ": unknown point-cloud extension (.bin, .pcd, .ply)");

  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw InputError(path + ": cannot open");
  const auto bytes = static_cast<size_t>(in.tellg());
  if (bytes % 16 != 0)
    throw InputError(path + ": truncated (" + std::to_string(bytes) + " bytes is not a whole number of 16-byte x y z intensity points)");
  std::vector<float> raw(bytes / 4);
  in.seekg(0);
  in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(bytes));
  if (!in) throw InputError(path + ": read error");
  Cloud out;
  out.reserve(bytes / 16);
  size_t absurd = 0;
  for (size_t i = 0; i + 3 < raw.size(); i += 4) {
    const Eigen::Vector3f p(raw[i], raw[i + 1], raw[i + 2]);
    if (!p.allFinite()) continue;
    // No LiDAR returns from 10 km: such values are bytes that are not float points.
    if (p.cwiseAbs().maxCoeff() > 1e4f) { ++absurd; continue; }
    out.push_back(p);
  }
  if (absurd * 10 > bytes / 16 + 10)
    throw InputError(path + ": corrupt (" + std::to_string(absurd) + " of " + std::to_string(bytes / 16) + " points are not plausible coordinates)");
  return out;
}

Cloud load_scan(const Sequence& seq, size_t k) {
  if (k >= seq.scans.size()) throw InputError(seq.dir + ": scan " + std::to_string(k) + " out of range");
  return load_cloud(seq.scans[k]);
}

void write_file_atomic(const std::string& path, const std::string& contents) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(tmp + ": cannot create");
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) { std::remove(tmp.c_str()); throw std::runtime_error(tmp + ": write failed"); }
  }
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd >= 0) { ::fsync(fd); ::close(fd); }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) { std::remove(tmp.c_str()); throw std::runtime_error(path + ": rename failed: " + ec.message()); }
}

void save_pcd_atomic(const std::string& path, const Cloud& points) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid()) + ".pcd";
  write_pcl_cloud_binary(tmp, points);
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) { std::remove(tmp.c_str()); throw std::runtime_error(path + ": rename failed: " + ec.message()); }
}

}  // namespace frame
