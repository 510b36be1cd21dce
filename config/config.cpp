// The config is described once, by visit_config(): the same walk parses YAML (strictly:
// every key must be known, every value checked), writes YAML, and so compares configs.
// A new parameter is one line there plus one line in defaults.yaml and SCHEMA.md.
#include "config/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <limits>
#include <set>
#include <sstream>

namespace frame {

namespace {

std::string join_message(const std::string& file, const std::string& key, const std::string& reason) {
  std::string m = file.empty() ? std::string("<config>") : file;
  if (!key.empty()) m += ": " + key;
  return m + ": " + reason;
}

// A check returns "" when the value is fine, else the reason it is not.
template <class T>
using Check = std::function<std::string(const T&)>;

Check<double> positive() {
  return [](const double& v) { return v > 0 && std::isfinite(v) ? "" : "must be > 0"; };
}
Check<double> non_negative() {
  return [](const double& v) { return v >= 0 && std::isfinite(v) ? "" : "must be >= 0"; };
}
Check<double> in_range(double lo, double hi) {
  return [lo, hi](const double& v) {
    if (v >= lo && v <= hi) return std::string();
    std::ostringstream s;
    s << "must be in [" << lo << ", " << hi << "]";
    return s.str();
  };
}
Check<int> int_range(int lo, int hi) {
  return [lo, hi](const int& v) {
    if (v >= lo && v <= hi) return std::string();
    return "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  };
}
Check<std::string> one_of(std::vector<std::string> allowed) {
  return [allowed](const std::string& v) {
    for (const auto& a : allowed)
      if (v == a) return std::string();
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    return "must be one of: " + list + " (got \"" + v + "\")";
  };
}
std::string robot_id_problem(const std::string& v) {
  if (v.empty() || v.size() > 64) return "must be 1 to 64 characters";
  for (char c : v)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-'))
      return std::string("may only contain letters, digits, '_' and '-' (got \"") + v + "\")";
  return "";
}
Check<std::string> robot_id_check() {
  return [](const std::string& v) { return robot_id_problem(v); };
}

// A ROS topic name: letters, digits, '_' and '/', not starting with a digit (ROS 2's rules,
// without namespaces' substitutions). `may_be_empty`: "" turns an output off.
Check<std::string> ros_topic_check(bool may_be_empty) {
  return [may_be_empty](const std::string& v) {
    if (v.empty()) return may_be_empty ? std::string() : std::string("must not be empty");
    if (v.size() > 200) return std::string("must be at most 200 characters");
    for (char c : v)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '/'))
        return "may only contain letters, digits, '_' and '/' (got \"" + v + "\")";
    const size_t first = v.find_first_not_of('/');
    if (first == std::string::npos || std::isdigit(static_cast<unsigned char>(v[first])))
      return "must name a topic that does not start with a digit (got \"" + v + "\")";
    if (v.find("//") != std::string::npos) return "must not contain \"//\" (got \"" + v + "\")";
    return std::string();
  };
}
// A tf frame name, with {robot} / {peer} placeholders.
Check<std::string> frame_name_check() {
  return [](const std::string& v) {
    if (v.empty() || v.size() > 200) return std::string("must be 1 to 200 characters");
    for (char c : v)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '/' || c == '{' || c == '}' || c == '-' || c == '.'))
        return "may only contain letters, digits and _ / - . { } (got \"" + v + "\")";
    return std::string();
  };
}

// ---- parsing ------------------------------------------------------------------------

class Parser {
 public:
  Parser(const YAML::Node& root, std::string file) : file_(std::move(file)) {
    if (root.IsNull()) {
      stack_.push_back({YAML::Node(YAML::NodeType::Map), ""});
    } else if (!root.IsMap()) {
      throw ConfigError(file_, "", "the document must be a mapping of keys");
    } else {
      stack_.push_back({root, ""});
    }
    seen_.emplace_back();
  }

  void begin(const std::string& name) {
    const YAML::Node& parent = top().node;
    const YAML::Node n = parent[name];
    const std::string path = key(name);
    seen_.back().insert(name);
    // (yaml-cpp: a missing key is an invalid node that cannot be assigned to.)
    if (!n.IsDefined() || n.IsNull()) {
      stack_.push_back({YAML::Node(YAML::NodeType::Map), path});
    } else if (!n.IsMap()) {
      throw ConfigError(file_, path, "must be a mapping of keys");
    } else {
      stack_.push_back({n, path});
    }
    seen_.emplace_back();
  }

  void end() {
    check_unknown();
    stack_.pop_back();
    seen_.pop_back();
  }

  void finish() { check_unknown(); }

  template <class T>
  void field(const std::string& name, T& value, const Check<T>& check = nullptr) {
    seen_.back().insert(name);
    const YAML::Node& parent = top().node;
    const YAML::Node n = parent[name];
    if (!n.IsDefined()) return;  // absent: the default stays
    const std::string path = key(name);
    T parsed = value;
    convert(n, path, parsed);
    if (check) {
      const std::string why = check(parsed);
      if (!why.empty()) throw ConfigError(file_, path, why);
    }
    value = parsed;
  }

 private:
  struct Level {
    YAML::Node node;
    std::string path;
  };
  Level& top() { return stack_.back(); }
  std::string key(const std::string& name) const {
    return stack_.back().path.empty() ? name : stack_.back().path + "." + name;
  }

  void check_unknown() {
    for (const auto& kv : top().node) {
      // A key that is a list or a mapping ("? [a]: 1") is no config key (and not a string).
      if (!kv.first.IsScalar())
        throw ConfigError(file_, key("?"), "a key must be a name, not a list or mapping (line " +
                                              std::to_string(kv.first.Mark().line + 1) + ")");
      const std::string k = kv.first.Scalar();
      if (!seen_.back().count(k)) throw ConfigError(file_, key(k), "unknown key");
    }
  }

  [[noreturn]] void bad(const std::string& path, const std::string& what, const YAML::Node& n) const {
    std::string got = n.IsScalar() ? "\"" + n.Scalar() + "\"" : (n.IsSequence() ? "a list" : "a mapping");
    throw ConfigError(file_, path, "expected " + what + ", got " + got + " (line " + std::to_string(n.Mark().line + 1) + ")");
  }

  void convert(const YAML::Node& n, const std::string& path, std::string& out) const {
    if (!n.IsScalar()) bad(path, "a string", n);
    out = n.Scalar();
  }
  void convert(const YAML::Node& n, const std::string& path, bool& out) const {
    if (!n.IsScalar()) bad(path, "true or false", n);
    const std::string s = n.Scalar();
    if (s == "true") out = true;
    else if (s == "false") out = false;
    else bad(path, "true or false", n);
  }
  void convert(const YAML::Node& n, const std::string& path, int& out) const {
    long long v = 0;
    if (!n.IsScalar() || !parse_integer(n.Scalar(), v) || v < std::numeric_limits<int>::min() ||
        v > std::numeric_limits<int>::max())
      bad(path, "an integer", n);
    out = static_cast<int>(v);
  }
  void convert(const YAML::Node& n, const std::string& path, size_t& out) const {
    // Index ranges: a non-negative integer or "end".
    if (n.IsScalar() && n.Scalar() == "end") {
      out = SIZE_MAX;
      return;
    }
    long long v = 0;
    if (!n.IsScalar() || !parse_integer(n.Scalar(), v) || v < 0) bad(path, "a non-negative integer or \"end\"", n);
    out = static_cast<size_t>(v);
  }
  void convert(const YAML::Node& n, const std::string& path, double& out) const {
    if (!n.IsScalar()) bad(path, "a number", n);
    const std::string s = n.Scalar();
    char* endp = nullptr;
    errno = 0;
    const double v = std::strtod(s.c_str(), &endp);
    if (s.empty() || endp != s.c_str() + s.size() || errno == ERANGE || !std::isfinite(v)) bad(path, "a number", n);
    out = v;
  }
  void convert(const YAML::Node& n, const std::string& path, std::vector<std::string>& out) const {
    if (!n.IsSequence()) bad(path, "a list of strings", n);
    out.clear();
    for (const auto& item : n) {
      if (!item.IsScalar()) bad(path, "a list of strings", item);
      out.push_back(item.Scalar());
    }
  }

  static bool parse_integer(const std::string& s, long long& v) {
    if (s.empty()) return false;
    char* endp = nullptr;
    errno = 0;
    v = std::strtoll(s.c_str(), &endp, 10);
    return endp == s.c_str() + s.size() && errno != ERANGE;
  }

  std::string file_;
  std::vector<Level> stack_;
  std::vector<std::set<std::string>> seen_;
};

// ---- writing ------------------------------------------------------------------------

class Writer {
 public:
  Writer() { out_ << YAML::BeginMap; }
  void begin(const std::string& name) { out_ << YAML::Key << name << YAML::Value << YAML::BeginMap; }
  void end() { out_ << YAML::EndMap; }
  void finish() { out_ << YAML::EndMap; }
  std::string text() const { return std::string(out_.c_str()) + "\n"; }

  template <class T>
  void field(const std::string& name, const T& value, const Check<T>& = nullptr) {
    out_ << YAML::Key << name << YAML::Value;
    write(value);
  }

 private:
  void write(const std::string& v) { out_ << YAML::DoubleQuoted << v; }
  void write(bool v) { out_ << (v ? "true" : "false"); }
  void write(int v) { out_ << v; }
  void write(size_t v) {
    if (v == SIZE_MAX) out_ << "end";
    else out_ << static_cast<unsigned long long>(v);
  }
  void write(double v) {
    // Shortest text that reads back as the same double (0.1, not 0.10000000000000001).
    for (int precision = 6; precision <= 17; ++precision) {
      std::ostringstream s;
      s << std::setprecision(precision) << v;
      if (precision == 17 || std::strtod(s.str().c_str(), nullptr) == v) {
        out_ << s.str();
        return;
      }
    }
  }
  void write(const std::vector<std::string>& v) {
    out_ << YAML::Flow << YAML::BeginSeq;
    for (const auto& s : v) out_ << YAML::DoubleQuoted << s;
    out_ << YAML::EndSeq;
  }
  YAML::Emitter out_;
};

// ---- the schema (keep in step with defaults.yaml and SCHEMA.md) ----------------------

template <class V, class C>
void visit_merge(V& v, C& m) {
  v.begin("descriptor");
  v.field("backend", m.descriptor.backend, Check<std::string>([](const std::string& s) {
            return s.empty() ? std::string("must not be empty") : std::string();
          }));
  v.field("sectors", m.descriptor.sectors, int_range(8, 128));
  v.field("rows", m.descriptor.rows, int_range(1, 180));
  v.field("band_deg", m.descriptor.band_deg, in_range(0.5, 90));
  v.field("band_floor_deg", m.descriptor.band_floor_deg, in_range(-90, 0));
  v.field("max_range_m", m.descriptor.max_range_m, positive());
  v.field("min_range_m", m.descriptor.min_range_m, non_negative());
  v.end();
  v.begin("candidates");
  v.field("neighbors_per_query", m.candidates.neighbors_per_query, int_range(1, 1000));
  v.field("max_candidates", m.candidates.max_candidates, int_range(1, 1000));
  v.field("min_separation_m", m.candidates.min_separation_m, non_negative());
  v.field("yaw_hypotheses", m.candidates.yaw_hypotheses, int_range(1, 16));
  v.end();
  v.begin("sphere");
  v.field("r", m.sphere.r, in_range(0.5, 500));
  v.field("voxel_m", m.sphere.voxel_m, in_range(0.0, 10));
  v.field("refine_r", m.sphere.refine_r, in_range(0.0, 500));
  v.field("refine_voxel_m", m.sphere.refine_voxel_m, in_range(0.0, 10));
  v.end();
  v.begin("coarse");
  v.field("search_xy_m", m.coarse.search_xy_m, non_negative());
  v.field("search_z_m", m.coarse.search_z_m, non_negative());
  v.field("yaw_search_deg", m.coarse.yaw_search_deg, in_range(0, 180));
  v.field("yaw_step_deg", m.coarse.yaw_step_deg, in_range(0.01, 180));
  v.field("voxel_m", m.coarse.voxel_m, positive());
  v.field("levels", m.coarse.levels, int_range(1, 8));
  v.field("support_m", m.coarse.support_m, non_negative());
  v.field("candidates", m.coarse.candidates, int_range(1, 1000));
  v.field("max_source_points", m.coarse.max_source_points, int_range(10, 10000000));
  v.field("threads", m.coarse.threads, int_range(0, 1024));
  v.end();
  v.begin("gicp");
  v.field("k_neighbors", m.gicp.k_neighbors, int_range(3, 200));
  v.field("plane_eps", m.gicp.plane_eps, in_range(1e-9, 1));
  v.field("max_correspondence_m", m.gicp.max_correspondence_m, positive());
  v.field("max_iterations", m.gicp.max_iterations, int_range(1, 10000));
  v.field("rotation_eps_rad", m.gicp.rotation_eps_rad, positive());
  v.field("translation_eps_m", m.gicp.translation_eps_m, positive());
  v.field("threads", m.gicp.threads, int_range(0, 1024));
  v.end();
  v.begin("verify");
  v.field("max_refined", m.verify.max_refined, int_range(1, 1000));
  v.field("settle_support", m.verify.settle_support, int_range(1, 1000));
  v.field("min_support", m.verify.min_support, int_range(0, 1000));
  v.field("max_rmse_m", m.verify.max_rmse_m, positive());
  v.field("min_inlier_ratio", m.verify.min_inlier_ratio, in_range(0, 1));
  v.field("inlier_m", m.verify.inlier_m, positive());
  v.field("max_surface_rms_m", m.verify.max_surface_rms_m, positive());
  v.field("surface_noise_factor", m.verify.surface_noise_factor, non_negative());
  v.field("blurred_surface_bend_share", m.verify.blurred_surface_bend_share, non_negative());
  v.field("blurred_surface_max_factor", m.verify.blurred_surface_max_factor, non_negative());
  v.field("min_eigenvalue", m.verify.min_eigenvalue, non_negative());
  v.field("agree_translation_m", m.verify.agree_translation_m, positive());
  v.field("agree_rotation_deg", m.verify.agree_rotation_deg, positive());
  v.field("bend_m_per_m", m.verify.bend_m_per_m, non_negative());
  v.field("bend_deg_per_m", m.verify.bend_deg_per_m, non_negative());
  v.field("max_bend_m", m.verify.max_bend_m, non_negative());
  v.field("max_bend_deg", m.verify.max_bend_deg, non_negative());
  v.field("independent_m", m.verify.independent_m, non_negative());
  v.field("look_alike_independent_m", m.verify.look_alike_independent_m, non_negative());
  v.field("look_alike_independence", m.verify.look_alike_independence);
  v.field("confirmations", m.verify.confirmations, int_range(0, 16));
  v.field("confirm_lead_eigenvalue", m.verify.confirm_lead_eigenvalue, non_negative());
  v.field("confirm_lead_inlier_ratio", m.verify.confirm_lead_inlier_ratio, in_range(0, 1));
  v.field("confirm_lead_fit_score", m.verify.confirm_lead_fit_score, in_range(-1, 1));
  v.field("confirm_lead_axis", m.verify.confirm_lead_axis);
  v.field("confirm_lead_sparse_side", m.verify.confirm_lead_sparse_side);
  v.field("confirm_sparse_side", m.verify.confirm_sparse_side);
  v.field("confirm_sparse_surface_inlier_ratio", m.verify.confirm_sparse_surface_inlier_ratio, in_range(0, 1));
  v.field("confirm_min_look_alike_q", m.verify.confirm_min_look_alike_q, non_negative());
  v.field("peer_look_alike", m.verify.peer_look_alike);
  v.field("peer_look_alike_independence", m.verify.peer_look_alike_independence);
  v.field("peer_look_alike_silent_own", m.verify.peer_look_alike_silent_own);
  v.field("path_clearance_m", m.verify.path_clearance_m, positive());
  v.field("max_path_collisions", m.verify.max_path_collisions, int_range(0, 1000000));
  v.field("path_grazes", m.verify.path_grazes);
  v.field("path_graze_window_m", m.verify.path_graze_window_m, positive());
  v.field("context", m.verify.context);
  v.field("wide_conditioning", m.verify.wide_conditioning);
  v.field("wide_search", m.verify.wide_search);
  v.end();
}

template <class V, class C>
void visit_config(V& v, C& c) {
  v.field("robot_id", c.robot_id, robot_id_check());
  v.field("state_dir", c.state_dir);
  v.field("log_level", c.log_level, one_of({"trace", "debug", "info", "warn", "error", "critical", "off"}));
  v.begin("network");
  v.field("backend", c.transport.backend, one_of({"fastdds", "cyclonedds", "inproc"}));
  v.field("domain_id", c.transport.domain_id, int_range(0, 232));
  v.field("interfaces", c.transport.interfaces, Check<std::vector<std::string>>([](const std::vector<std::string>& l) {
            for (const auto& s : l)
              if (s.empty()) return std::string("an interface name must not be empty");
            return std::string();
          }));
  v.field("peers", c.transport.peers);
  v.field("discovery_server", c.transport.discovery_server);
  v.field("history_depth", c.transport.history_depth, int_range(1, 100000));
  v.field("shared_memory", c.transport.shared_memory);
  v.end();
  v.begin("security");
  auto& s = c.transport.security;
  v.field("enabled", s.enabled);
  v.field("identity_ca", s.identity_ca);
  v.field("certificate", s.certificate);
  v.field("private_key", s.private_key);
  v.field("permissions_ca", s.permissions_ca);
  v.field("governance", s.governance);
  v.field("permissions", s.permissions);
  v.end();
  v.begin("input");
  v.field("source", c.input.source, one_of({"replay", "dds", "api", "ros2"}));
  v.field("sequence", c.input.sequence);
  v.field("rate_hz", c.input.rate_hz, in_range(0.001, 10000));
  v.field("first", c.input.first);
  v.field("last", c.input.last);
  v.end();
  v.begin("ros2");
  auto& r = c.ros2;
  v.field("enabled", r.enabled);
  v.field("backend", r.backend, one_of({"fastdds", "cyclonedds"}));
  v.field("domain_id", r.domain_id, int_range(0, 232));
  v.field("cloud_topic", r.cloud_topic, ros_topic_check(false));
  v.field("cloud_reliable", r.cloud_reliable);
  v.field("cloud_frame", r.cloud_frame, one_of({"map", "sensor"}));
  v.field("pose_topic", r.pose_topic, ros_topic_check(false));
  v.field("pose_type", r.pose_type, one_of({"odometry", "pose_stamped"}));
  v.field("pose_reliable", r.pose_reliable);
  v.field("stamp_tolerance_s", r.stamp_tolerance_s, in_range(0.0, 10.0));
  v.field("keyframe_distance_m", r.keyframe_distance_m, in_range(0.0, 1000.0));
  v.field("keyframe_angle_deg", r.keyframe_angle_deg, in_range(0.0, 360.0));
  v.field("max_cloud_points", r.max_cloud_points, int_range(1000, 1 << 24));
  v.field("map_frame", r.map_frame, frame_name_check());
  v.field("peer_map_frame", r.peer_map_frame, frame_name_check());
  v.field("tf_topic", r.tf_topic, ros_topic_check(true));
  v.field("map_topic", r.map_topic, ros_topic_check(true));
  v.field("map_period_s", r.map_period_s, in_range(0.1, 3600.0));
  v.field("map_voxel_m", r.map_voxel_m, in_range(0.01, 10.0));
  v.end();
  v.begin("daemon");
  auto& d = c.daemon;
  v.field("map_voxel_m", d.map_voxel_m, in_range(0.01, 10));
  v.field("batch_size", d.batch_size, int_range(1, 10000));
  v.field("batch_period_s", d.batch_period_s, positive());
  v.field("status_period_s", d.status_period_s, positive());
  v.field("peer_timeout_s", d.peer_timeout_s, positive());
  v.field("min_keyframes", d.min_keyframes, int_range(1, 1000000));
  v.field("remerge_growth", d.remerge_growth, positive());
  v.field("submap_timeout_s", d.submap_timeout_s, positive());
  v.field("submap_retries", d.submap_retries, int_range(0, 100));
  // At most the points a requester accepts in one sphere (transport::WireLimits).
  v.field("submap_max_points", d.submap_max_points, int_range(100, 1 << 20));
  v.field("submap_voxel_m", d.submap_voxel_m, in_range(0.0, 10));
  v.field("compose", d.compose);
  v.field("retry_unanswered_s", d.retry_unanswered_s, positive());
  v.field("refresh_s", d.refresh_s, positive());
  v.field("merge_workers", d.merge_workers, int_range(1, 64));
  v.field("max_sphere_radius_m", d.max_sphere_radius_m, in_range(1.0, 500.0));
  v.field("sphere_queue_per_requester", d.sphere_queue_per_requester, int_range(1, 1000));
  v.end();
  v.begin("swarm");
  // swarm.robots is the transport's (secured: one partition a robot) and the daemon's
  // (the identity allow-list): one list, kept in TransportConfig.
  v.field("robots", c.transport.swarm_robots, Check<std::vector<std::string>>([](const std::vector<std::string>& l) {
            for (const auto& id : l)
              if (const std::string why = robot_id_problem(id); !why.empty()) return "\"" + id + "\": " + why;
            return std::string();
          }));
  v.end();
  visit_merge(v, c.merge);
  v.finish();
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path, "", "cannot read the file");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void resolve(std::string& p, const std::string& base_dir) {
  if (p.empty() || base_dir.empty()) return;
  const std::filesystem::path path(p);
  if (path.is_relative()) p = (std::filesystem::path(base_dir) / path).lexically_normal().string();
}

// Security enabled: every file must be there and readable now, not at the first handshake.
void check_security_files(transport::SecurityConfig& s, const std::string& file, const std::string& base_dir) {
  const std::pair<const char*, std::string*> files[] = {
      {"identity_ca", &s.identity_ca},       {"certificate", &s.certificate},
      {"private_key", &s.private_key},       {"permissions_ca", &s.permissions_ca},
      {"governance", &s.governance},         {"permissions", &s.permissions}};
  for (const auto& [key, path] : files) {
    resolve(*path, base_dir);
    if (!s.enabled) continue;
    const std::string k = std::string("security.") + key;
    if (path->empty()) throw ConfigError(file, k, "required when security.enabled is true");
    std::error_code ec;
    if (!std::filesystem::is_regular_file(*path, ec))
      throw ConfigError(file, k, "\"" + *path + "\" is not a file");
    std::ifstream in(*path, std::ios::binary);
    if (!in || in.peek() == std::ifstream::traits_type::eof())
      throw ConfigError(file, k, "cannot read \"" + *path + "\" (or it is empty)");
  }
}

}  // namespace

ConfigError::ConfigError(const std::string& file, const std::string& key, const std::string& reason)
    : std::runtime_error(join_message(file, key, reason)), file_(file), key_(key), reason_(reason) {}

DaemonConfig parse_config(const std::string& yaml, const std::string& file, const std::string& base_dir) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ConfigError(file, "", "not valid YAML (line " + std::to_string(e.mark.line + 1) + "): " + e.msg);
  }
  DaemonConfig c;
  Parser p(root, file);
  visit_config(p, c);
  // Cross-field rules.
  if (c.input.source == "replay" && c.input.sequence.empty())
    throw ConfigError(file, "input.sequence", "required when input.source is \"replay\"");
  if (c.input.last != SIZE_MAX && c.input.last <= c.input.first)
    throw ConfigError(file, "input.last", "must be greater than input.first");
  if (c.input.source == "ros2" && !c.ros2.enabled)
    throw ConfigError(file, "ros2.enabled", "must be true when input.source is \"ros2\"");
  resolve(c.input.sequence, base_dir);
  resolve(c.state_dir, base_dir);
  check_security_files(c.transport.security, file, base_dir);
  c.transport.subscribe_keyframes = c.input.source == "dds";
  c.transport.participant_name = "framed-" + c.robot_id;
  c.transport.robot_id = c.robot_id;
  const auto& swarm = c.transport.swarm_robots;
  if (!swarm.empty() && std::find(swarm.begin(), swarm.end(), c.robot_id) == swarm.end())
    throw ConfigError(file, "swarm.robots", "does not list this robot's robot_id \"" + c.robot_id + "\"");
  return c;
}

DaemonConfig load_config(const std::string& path) {
  const std::string text = read_file(path);
  const std::string dir = std::filesystem::absolute(path).parent_path().string();
  return parse_config(text, path, dir);
}

MergeConfig load_merge_config(const std::string& path) { return load_config(path).merge; }

std::string to_yaml(const DaemonConfig& config) {
  Writer w;
  visit_config(w, config);
  return w.text();
}

bool same_config(const DaemonConfig& a, const DaemonConfig& b, std::string* first_difference) {
  std::istringstream sa(to_yaml(a)), sb(to_yaml(b));
  std::string la, lb;
  while (true) {
    const bool ga = static_cast<bool>(std::getline(sa, la));
    const bool gb = static_cast<bool>(std::getline(sb, lb));
    if (!ga && !gb) return true;
    if (!ga || !gb || la != lb) {
      if (first_difference) *first_difference = "\"" + (ga ? la : "<end>") + "\" vs \"" + (gb ? lb : "<end>") + "\"";
      return false;
    }
  }
}

}  // namespace frame
