#include "core/io/frame_indexed.hpp"

#include "core/io/sequence.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

namespace frame {

namespace {

// Calls take(ids, T) for every line that is not blank or a comment: `n_ints` frame
// numbers, then a 3x4 pose.
void for_each_line(const std::string& path, int n_ints,
                   const std::function<void(const std::vector<int>&, const Pose&)>& take) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open");
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[line.find_first_not_of(" \t")] == '#') continue;
    std::istringstream ls(line);
    std::vector<int> ids(static_cast<size_t>(n_ints));
    for (int& id : ids)
      if (!(ls >> id) || id < 0)
        throw InputError(path + ":" + std::to_string(n) + ": expected " + std::to_string(n_ints) +
                         " frame number(s) then 12 numbers");
    std::string rest;
    std::getline(ls, rest);
    const auto T = parse_pose_line(rest);
    if (!T) throw InputError(path + ":" + std::to_string(n) + ": expected 12 numbers (3x4 row-major) after the frame number(s)");
    take(ids, *T);
  }
}

}  // namespace

std::vector<IndexedPose> read_indexed_poses(const std::string& path) {
  std::vector<IndexedPose> out;
  for_each_line(path, 1, [&](const std::vector<int>& id, const Pose& T) { out.push_back({id[0], T}); });
  return out;
}

std::vector<ScanPair> read_scan_pairs(const std::string& path) {
  std::vector<ScanPair> out;
  for_each_line(path, 2, [&](const std::vector<int>& id, const Pose& T) { out.push_back({id[0], id[1], T}); });
  return out;
}

std::string indexed_scan_path(const std::string& dir, int frame) {
  char name[32];
  std::snprintf(name, sizeof name, "/%06d", frame);
  const std::string base = dir + name;
  return std::filesystem::exists(base + ".bin") ? base + ".bin" : base + ".pcd";
}

}  // namespace frame
