// The text files of a sequence directory parsed from memory: poses.txt, times.txt,
// calib.txt and sensor.yaml. open_sequence (sequence.hpp) reads each file with
// read_file_bounded and calls these; the fuzz targets (tests/fuzz/) call them directly.
// Each throws InputError "<file>:<line>: <what is wrong>".
#pragma once

#include "core/common/types.hpp"

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace frame {

// poses.txt / times.txt of a million scans is ~120 MB; more is not a sequence file.
constexpr size_t kMaxSequenceTextBytes = size_t{256} << 20;
// sensor.yaml and calib.txt are a few lines.
constexpr size_t kMaxSmallTextBytes = 64 * 1024;
// calib.txt's Tr is the extrinsic between two sensors of one robot: metres, never more.
constexpr double kMaxCalibTranslationM = 100.0;
// sensor.yaml ranges: what any LiDAR sold has, with margin (beams 0 = unknown).
constexpr int kMaxBeams = 1024;
constexpr double kMaxSensorRangeM = 10000.0;
constexpr double kMaxRangeNoiseM = 10.0;
// Flow collections ("[[[...") nest no deeper in a sensor file; deeper input is refused
// before yaml-cpp, whose parser recurses once a level.
constexpr size_t kMaxYamlFlowDepth = 16;

// One rigid pose a line (12 numbers, 3x4 row-major), each checked by frame::pose_problem.
std::vector<Pose> parse_poses(std::string_view text, const std::string& file);
// One time (s) a line, finite, non-negative and non-decreasing; `expected` of them.
std::vector<double> parse_times(std::string_view text, const std::string& file, size_t expected);
// The "Tr:" line of a KITTI calib.txt (velodyne -> camera).
Pose parse_calib_tr(std::string_view text, const std::string& file);
// beams, vfov_min_deg, vfov_max_deg, max_range_m (+ name, horizontal_resolution_deg,
// range_noise_m, checked and not used).
SensorInfo parse_sensor_yaml(const std::string& text, const std::string& file);

}  // namespace frame
