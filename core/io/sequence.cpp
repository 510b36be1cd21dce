#include "core/io/sequence.hpp"

#include "core/io/atomic_file.hpp"
#include "core/io/pcd_writer.hpp"
#include "core/io/point_file.hpp"
#include "core/io/text_readers.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

namespace fs = std::filesystem;

namespace frame {

namespace {

std::string scan_name(size_t k) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%06zu", k);
  return buf;
}

}  // namespace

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
  const std::string poses = dir + "/poses.txt";
  if (!fs::exists(poses)) throw InputError(poses + ": cannot open (a sequence needs poses.txt)");
  seq.poses = parse_poses(read_file_bounded(poses, kMaxSequenceTextBytes), poses);
  if (const std::string calib = dir + "/calib.txt"; fs::exists(calib)) {
    const Pose Tr = parse_calib_tr(read_file_bounded(calib, kMaxSmallTextBytes), calib);
    // KITTI poses are of the left camera: T_velo = Tr^-1 * P * Tr.
    for (auto& P : seq.poses) P = Tr.inverse() * P * Tr;
  }
  if (const std::string times = dir + "/times.txt"; fs::exists(times))
    seq.times = parse_times(read_file_bounded(times, kMaxSequenceTextBytes), times, seq.poses.size());
  if (const std::string sensor = dir + "/sensor.yaml"; fs::exists(sensor)) {
    seq.sensor = parse_sensor_yaml(read_file_bounded(sensor, kMaxSmallTextBytes), sensor);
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
  Cloud (*parse)(std::string_view, const std::string&) = nullptr;
  if (ext == ".pcd") parse = parse_pcd;
  else if (ext == ".ply") parse = parse_ply;
  else if (ext == ".bin") parse = parse_kitti_bin;
  else throw InputError(path + ": unknown point-cloud extension (.bin, .pcd, .ply)");
  // One buffer a thread, reused by the scans it reads (loaders read scans on every core).
  // One kept beyond a scan's usual size would hold that memory for the thread's life.
  constexpr size_t kKeptBufferBytes = 16u << 20;
  thread_local std::vector<char> buffer;
  const Cloud cloud = parse(read_file_bounded(path, kMaxCloudFileBytes, buffer), path);
  if (buffer.size() > kKeptBufferBytes) std::vector<char>().swap(buffer);
  return cloud;
}

Cloud load_scan(const Sequence& seq, size_t k) {
  if (k >= seq.scans.size()) throw InputError(seq.dir + ": scan " + std::to_string(k) + " out of range");
  Cloud c = load_cloud(seq.scans[k]);
  // A scan with no finite point is no scan (empty, all-NaN, all-Inf): it is skipped as a
  // corrupt one is, so that a sequence of them is bad input, not "no overlap".
  if (c.empty()) throw InputError(seq.scans[k] + ": no usable point (empty, or every point is NaN or Inf)");
  return c;
}

void save_pcd_atomic(const std::string& path, const Cloud& points) {
  write_file_atomic(path, encode_pcd_binary(points));
}

}  // namespace frame
