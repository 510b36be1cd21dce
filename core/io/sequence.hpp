// A sequence directory: the input of every tool.
//   poses.txt            line k = T_map_sensor of scan k, 12 numbers, 3x4 row-major
//   velodyne/NNNNNN.bin  KITTI float32 x y z intensity  (or scans/NNNNNN.pcd | .ply)
//   calib.txt            optional KITTI "Tr:" line; the poses are then camera-frame
//   times.txt            optional, one time a scan
//   sensor.yaml          optional: beams, vfov_min_deg, vfov_max_deg, max_range_m
#pragma once

#include "core/common/types.hpp"
#include "core/io/atomic_file.hpp"  // write_file_atomic, for the files beside a sequence

#include <optional>
#include <stdexcept>
#include <string>

namespace frame {

// Bad input: the message names the file and, where there is one, the line.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class ScanFormat { KittiBin, Pcd, Ply };

struct Sequence {
  std::string dir;
  std::vector<Pose> poses;         // T_map_sensor of every scan (calib applied)
  std::vector<double> times;       // empty when times.txt is absent
  std::vector<std::string> scans;  // path of scan k
  ScanFormat format = ScanFormat::KittiBin;
  SensorInfo sensor;               // from sensor.yaml, else estimated from the first scan (core/scan/sensor.hpp)
  bool has_sensor_yaml = false;
  size_t size() const { return poses.size(); }
};

// Parses poses, calib, times and sensor.yaml, and checks that every scan file exists.
// Throws InputError naming the file and the line.
Sequence open_sequence(const std::string& dir);

// Reads scan k. A truncated or corrupt file, or one with no finite point, throws InputError
// (callers skip it with a warning); non-finite points are dropped, never passed on.
Cloud load_scan(const Sequence& seq, size_t k);

// Reads one point-cloud file (.bin KITTI, .pcd, .ply) by its extension, through the
// validating readers of point_file.hpp (no third-party reader sees the bytes).
Cloud load_cloud(const std::string& path);

// Writes a binary PCD (core/io/pcd_writer.hpp) atomically and durably (core/io/atomic_file.hpp).
void save_pcd_atomic(const std::string& path, const Cloud& points);

// Parses a 3x4 row-major line of 12 numbers; nullopt when it is not one.
std::optional<Pose> parse_pose_line(const std::string& line);

// Writes poses.txt lines (the inverse of parse_pose_line).
std::string format_pose_line(const Pose& T);


}  // namespace frame
