#include "core/io/text_readers.hpp"

#include "core/common/pose_check.hpp"
#include "core/io/sequence.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdlib>
#include <sstream>

namespace frame {

namespace {

std::string at(const std::string& file, size_t line) { return file + ":" + std::to_string(line) + ": "; }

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

Pose pose_from12(const std::vector<double>& v) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = v[4 * r + c];
  Pose T;
  T.matrix() = M;
  return T;
}

// Calls f(line_number, line) for every line of a text.
template <class F>
void for_each_line(std::string_view text, F&& f) {
  size_t pos = 0, n = 0;
  while (pos < text.size()) {
    size_t eol = text.find('\n', pos);
    if (eol == std::string_view::npos) eol = text.size();
    f(++n, std::string(text.substr(pos, eol - pos)));
    pos = eol + 1;
  }
}

// Calls f(line_number, numbers) for every non-blank line; a token that is not a finite
// number is an error naming the file and the line.
template <class F>
void for_each_number_line(std::string_view text, const std::string& file, F&& f) {
  for_each_line(text, [&](size_t n, const std::string& line) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) return;
    bool ok = false;
    const auto v = numbers(line, &ok);
    if (!ok) throw InputError(at(file, n) + "not a number in \"" + line.substr(0, 60) + "\"");
    f(n, v);
  });
}

// Fails when flow collections nest deeper than kMaxYamlFlowDepth.
void check_yaml_depth(const std::string& text, const std::string& file) {
  size_t depth = 0, line = 1;
  for (char c : text) {
    if (c == '\n') ++line;
    if (c == '[' || c == '{') {
      if (++depth > kMaxYamlFlowDepth)
        throw InputError(at(file, line) + "nested deeper than " + std::to_string(kMaxYamlFlowDepth) + " levels");
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
}

double finite_in(const YAML::Node& v, const std::string& file, const std::string& key, double lo, double hi) {
  const double x = v.as<double>();
  if (!std::isfinite(x) || x < lo || x > hi)
    throw InputError(at(file, v.Mark().line + 1) + key + " must be a finite number in [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "]");
  return x;
}

}  // namespace

std::optional<Pose> parse_pose_line(const std::string& line) {
  bool ok = false;
  const auto v = numbers(line, &ok);
  if (!ok || v.size() != 12) return std::nullopt;
  const Pose T = pose_from12(v);
  if (pose_problem(T)) return std::nullopt;
  return T;
}

std::vector<Pose> parse_poses(std::string_view text, const std::string& file) {
  std::vector<Pose> poses;
  for_each_number_line(text, file, [&](size_t n, const std::vector<double>& v) {
    if (v.size() != 12) throw InputError(at(file, n) + "expected 12 numbers (3x4 row-major pose), got " + std::to_string(v.size()));
    const Pose T = pose_from12(v);
    if (const auto problem = pose_problem(T)) throw InputError(at(file, n) + describe(*problem));
    poses.push_back(T);
  });
  if (poses.empty()) throw InputError(file + ": no poses");
  return poses;
}

std::vector<double> parse_times(std::string_view text, const std::string& file, size_t expected) {
  std::vector<double> t;
  for_each_number_line(text, file, [&](size_t n, const std::vector<double>& v) {
    if (v.size() != 1) throw InputError(at(file, n) + "expected one time in seconds");
    if (v[0] < 0) throw InputError(at(file, n) + "a time is never negative");
    if (!t.empty() && v[0] < t.back()) throw InputError(at(file, n) + "times go backwards");
    t.push_back(v[0]);
  });
  if (t.size() != expected)
    throw InputError(file + ": " + std::to_string(t.size()) + " times for " + std::to_string(expected) + " poses");
  return t;
}

Pose parse_calib_tr(std::string_view text, const std::string& file) {
  std::optional<Pose> tr;
  for_each_line(text, [&](size_t n, const std::string& line) {
    if (tr || line.rfind("Tr:", 0) != 0) return;
    bool ok = false;
    const auto v = numbers(line.substr(3), &ok);
    if (!ok || v.size() != 12) throw InputError(at(file, n) + "Tr: needs 12 numbers");
    const Pose T = pose_from12(v);
    if (const auto problem = pose_problem(T)) throw InputError(at(file, n) + "Tr: " + describe(*problem));
    if (T.translation().norm() > kMaxCalibTranslationM)
      throw InputError(at(file, n) + "Tr: a sensor-to-sensor offset beyond " + std::to_string(kMaxCalibTranslationM) + " m");
    tr = T;
  });
  if (!tr) throw InputError(file + ": no \"Tr:\" line");
  return *tr;
}

SensorInfo parse_sensor_yaml(const std::string& text, const std::string& file) {
  SensorInfo s;
  s.estimated = false;
  check_yaml_depth(text, file);
  try {
    const YAML::Node y = YAML::Load(text);
    if (!y.IsMap()) throw InputError(file + ": expected a map of sensor keys");
    for (const auto& kv : y) {
      const std::string key = kv.first.as<std::string>();
      const YAML::Node& v = kv.second;
      if (key == "beams") {
        s.beams = v.as<int>();
        if (s.beams < 0 || s.beams > kMaxBeams)
          throw InputError(at(file, v.Mark().line + 1) + "beams must be 0 (unknown) to " + std::to_string(kMaxBeams));
      } else if (key == "vfov_min_deg") s.vfov_min_deg = finite_in(v, file, key, -90, 90);
      else if (key == "vfov_max_deg") s.vfov_max_deg = finite_in(v, file, key, -90, 90);
      else if (key == "max_range_m") s.max_range_m = finite_in(v, file, key, 0, kMaxSensorRangeM);
      else if (key == "horizontal_resolution_deg") finite_in(v, file, key, 0, 360);
      else if (key == "range_noise_m") finite_in(v, file, key, 0, kMaxRangeNoiseM);
      else if (key == "name") v.as<std::string>();
      else throw InputError(file + ": unknown key \"" + key + "\" (known: beams, vfov_min_deg, vfov_max_deg, max_range_m, name)");
    }
  } catch (const YAML::Exception& e) {
    throw InputError(file + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  if (s.vfov_min_deg >= s.vfov_max_deg || s.max_range_m <= 0)
    throw InputError(file + ": inconsistent sensor (vfov_min_deg < vfov_max_deg, max_range_m > 0)");
  return s;
}

}  // namespace frame
