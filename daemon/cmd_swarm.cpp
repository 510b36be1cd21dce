// `frame peers`, `frame results`, `frame export`: read a running swarm over DDS as one more
// participant (daemon/swarm_view.hpp). The participant binds to loopback unless --config
// names a robot config whose network section says otherwise.
#include "daemon/commands.hpp"
#include "daemon/network_program.hpp"

#include "config/config.hpp"
#include "core/io/sequence.hpp"
#include "core/submap/voxel.hpp"
#include "daemon/swarm_view.hpp"
#include "daemon/topdown_png.hpp"
#include "daemon/transform_json.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <thread>

namespace frame::cli {

namespace {

using daemon::SwarmView;
using json = nlohmann::json;

std::unique_ptr<SwarmView> listen(const transport::TransportConfig& t, double wait_s) {
  auto view = std::make_unique<SwarmView>(t);
  view->start();
  std::this_thread::sleep_for(std::chrono::duration<double>(wait_s));
  return view;
}

double yaw_deg(const Pose& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)) * 180.0 / M_PI; }

int run_peers(const NetOptions& o, CLI::App* cmd) {
  const transport::TransportConfig net = transport_config(o, cmd);
  auto view = listen(net, o.wait_s);
  const auto robots = view->robots();
  const double now = view->now();
  json out = json::array();
  if (!o.json_out) std::printf("%-16s %-8s %-10s %-10s %9s %11s  %-16s %s\n", "ROBOT", "VERSION", "BACKEND", "STATE",
                               "KEYFRAMES", "MAP_POINTS", "INSTANCE", "LAST_SEEN");
  for (const auto& [id, r] : robots) {
    int live = 0;
    for (const auto& [inst, t] : r.instances) live += (now - t < 3.0 * o.wait_s + 2.0) ? 1 : 0;
    const std::string state = r.last_seen < 0 ? "no-status" : (live > 1 ? "id-collision" : "alive");
    char inst[32];
    std::snprintf(inst, sizeof inst, "%016llx", static_cast<unsigned long long>(r.status.instance));
    const double ago = r.last_seen < 0 ? -1 : now - r.last_seen;
    if (o.json_out) {
      out.push_back({{"robot", id}, {"version", r.status.version}, {"backend", r.status.descriptor_backend},
                     {"state", state}, {"keyframes", r.status.keyframes}, {"map_points", r.status.map_points},
                     {"instance", inst}, {"last_seen_s", ago}, {"descriptor_keyframes", r.keyframes.size()}});
    } else {
      std::printf("%-16s %-8s %-10s %-10s %9u %11llu  %-16s %s\n", id.c_str(), r.status.version.c_str(),
                  r.status.descriptor_backend.c_str(), state.c_str(), r.status.keyframes,
                  static_cast<unsigned long long>(r.status.map_points), inst,
                  ago < 0 ? "-" : (std::to_string(static_cast<int>(ago * 1000)) + " ms ago").c_str());
    }
  }
  if (o.json_out) std::cout << out.dump(1) << "\n";
  else if (robots.empty()) std::printf("(no robot heard in %.1f s on %s)\n", o.wait_s, describe_network(net).c_str());
  return kExitOk;
}

int run_results(const NetOptions& o, CLI::App* cmd) {
  const transport::TransportConfig net = transport_config(o, cmd);
  auto view = listen(net, o.wait_s);
  const auto results = view->results();
  json out = json::array();
  if (!o.json_out)
    std::printf("%-12s %-12s %-10s %9s %9s %8s %8s %7s %7s %6s  %s\n", "ROBOT", "<- PEER", "STATUS", "TX", "TY", "TZ",
                "YAW_DEG", "RMSE_M", "INLIERS", "KF", "VIA");
  for (const auto& r : results) {
    const Pose T = daemon::from_pose12(r.T_own_peer);
    if (o.json_out) {
      out.push_back({{"robot", r.robot_id}, {"peer", r.peer_id}, {"status", r.status}, {"T_own_peer", daemon::transform_json(T)},
                     {"own_keyframe", r.own_keyframe}, {"peer_keyframe", r.peer_keyframe}, {"fitness", r.fitness},
                     {"rmse_m", r.rmse_m}, {"inlier_ratio", r.inlier_ratio}, {"min_eigenvalue", r.min_eigenvalue},
                     {"stamp", r.stamp}, {"via", r.via}});
    } else {
      const std::string kf = std::to_string(r.own_keyframe) + "/" + std::to_string(r.peer_keyframe);
      std::printf("%-12s %-12s %-10s %9.3f %9.3f %8.3f %8.2f %7.3f %7.2f %6s  %s\n", r.robot_id.c_str(),
                  r.peer_id.c_str(), r.status.c_str(), T.translation().x(), T.translation().y(), T.translation().z(),
                  yaw_deg(T), r.rmse_m, r.inlier_ratio, kf.c_str(), r.via.c_str());
    }
  }
  if (o.json_out) std::cout << out.dump(1) << "\n";
  else if (results.empty()) std::printf("(no merge result heard in %.1f s on %s)\n", o.wait_s, describe_network(net).c_str());
  return kExitOk;
}

struct ExportOptions {
  std::string out;
  std::string reference;
  double radius = 20.0;
  double voxel = 0.1;
  double timeout = 3.0;
  std::string png;
  bool allow_partial = false;
  std::vector<std::string> labels;  // ROBOT=TEXT for the PNG's legend (its LiDAR)
};

// Why a robot the swarm knows of is, or is not, in the merged map.
enum class ExportState { reference, merged, no_transform, no_map, not_heard };

const char* to_string(ExportState s) {
  switch (s) {
    case ExportState::reference: return "reference";
    case ExportState::merged: return "merged";
    case ExportState::no_transform: return "no_transform";
    case ExportState::no_map: return "no_map";
    case ExportState::not_heard: return "not_heard";
  }
  return "?";
}

struct ExportRobot {
  ExportState state = ExportState::not_heard;
  size_t points = 0;
  SwarmView::FetchStats fetch;
  std::optional<Pose> T_ref_robot;
};

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s.empty() ? "none" : s;
}

int run_export(const NetOptions& o, const ExportOptions& e, CLI::App* cmd) {
  const transport::TransportConfig net = transport_config(o, cmd);
  auto view = listen(net, o.wait_s);
  const auto robots = view->robots();
  std::vector<std::string> heard;
  for (const auto& [id, r] : robots) heard.push_back(id);
  // An unknown reference robot is named before any map is fetched.
  if (!e.reference.empty() && !robots.count(e.reference))
    throw InputError("--frame " + e.reference + ": no such robot heard in " + std::to_string(o.wait_s).substr(0, 4) +
                     " s on " + describe_network(net) + " (heard: " + join(heard) + ")");
  const std::string ref = e.reference.empty() ? view->default_reference() : e.reference;
  if (ref.empty()) throw std::runtime_error("no robot heard in " + std::to_string(o.wait_s).substr(0, 4) + " s on " +
                                            describe_network(net) + ": nothing to export");
  const auto frames = view->frames_from(ref);

  // Every robot the swarm knows of: heard, named by a result, or listed in swarm.robots.
  std::map<std::string, ExportRobot> all;
  for (const auto& id : heard) all[id];
  for (const auto& r : view->results()) all[r.robot_id], all[r.peer_id];
  for (const auto& id : net.swarm_robots) all[id];

  VoxelMap merged(e.voxel);
  daemon::Panel before, after;
  size_t i = 0, total_bytes = 0;
  for (auto& [id, x] : all) {
    const auto colour = daemon::robot_colour(i++);
    if (!robots.count(id)) {
      std::fprintf(stderr, "%-12s NOT MERGED (not heard: named by %s)\n", id.c_str(),
                   std::find(net.swarm_robots.begin(), net.swarm_robots.end(), id) != net.swarm_robots.end()
                       ? "swarm.robots" : "a result");
      continue;
    }
    const Cloud own_frame = view->fetch_map(id, e.radius, e.voxel, e.timeout, &x.fetch);
    total_bytes += x.fetch.bytes;
    x.points = own_frame.size();
    before.layers.push_back({own_frame, colour, id});
    auto f = frames.find(id);
    if (own_frame.empty()) {
      x.state = ExportState::no_map;
      std::fprintf(stderr, "%-12s %8zu points  %d/%d spheres  NOT MERGED (no map points received)\n", id.c_str(),
                   own_frame.size(), x.fetch.answered, x.fetch.spheres);
      continue;
    }
    if (f == frames.end()) {
      x.state = ExportState::no_transform;
      std::fprintf(stderr, "%-12s %8zu points  %d/%d spheres  NOT MERGED (no result links it to %s)\n", id.c_str(),
                   own_frame.size(), x.fetch.answered, x.fetch.spheres, ref.c_str());
      continue;
    }
    x.state = id == ref ? ExportState::reference : ExportState::merged;
    x.T_ref_robot = f->second;
    Cloud moved;
    moved.reserve(own_frame.size());
    const Eigen::Matrix3f R = f->second.linear().cast<float>();
    const Eigen::Vector3f t = f->second.translation().cast<float>();
    for (const auto& p : own_frame) moved.emplace_back(R * p + t);
    merged.insert(moved);
    after.layers.push_back({std::move(moved), colour, id});
    std::fprintf(stderr, "%-12s %8zu points  %d/%d spheres  %s\n", id.c_str(), own_frame.size(), x.fetch.answered,
                 x.fetch.spheres, id == ref ? "reference frame" : "merged");
  }
  const Cloud points = merged.points();
  if (points.empty()) throw std::runtime_error("no map points received (are the daemons answering?)");
  save_pcd_atomic(e.out, points);
  std::fprintf(stderr, "wrote %s: %zu points in %s's frame (%zu KiB of spheres)\n", e.out.c_str(), points.size(),
               ref.c_str(), total_bytes / 1024);
  if (!e.png.empty()) {
    daemon::TopdownOptions png;
    png.title = "FRAME: " + std::to_string(after.layers.size()) + " of " + std::to_string(all.size()) +
                " maps merged in " + ref + "'s frame";
    for (const auto& l : e.labels) {
      const auto eq = l.find('=');
      if (eq == std::string::npos || eq == 0) throw InputError("--label: expected ROBOT=TEXT, got \"" + l + "\"");
      png.sensors[l.substr(0, eq)] = l.substr(eq + 1);
    }
    before.caption = "BEFORE: EACH MAP IN ITS OWN FRAME";
    after.caption = "AFTER: MERGED IN " + ref + "'S FRAME";
    daemon::write_before_after_png(e.png, before, after, png);
    std::fprintf(stderr, "wrote %s: left, every map in its own frame (before); middle, merged (after); right, the "
                         "overlap zoomed in\n", e.png.c_str());
  }

  std::vector<std::string> missing;
  bool only_unlinked = true;
  for (const auto& [id, x] : all)
    if (x.state != ExportState::reference && x.state != ExportState::merged) {
      missing.push_back(id + " (" + to_string(x.state) + ")");
      only_unlinked = only_unlinked && x.state == ExportState::no_transform;
    }
  if (o.json_out) {
    json j;
    j["output"] = e.out;
    j["png"] = e.png.empty() ? json(nullptr) : json(e.png);
    j["reference"] = ref;
    j["points"] = points.size();
    j["voxel_m"] = e.voxel;
    j["sphere_bytes"] = total_bytes;
    j["partial"] = !missing.empty();
    j["robots"] = json::array();
    for (const auto& [id, x] : all)
      j["robots"].push_back({{"robot", id},
                             {"state", to_string(x.state)},
                             {"points", x.points},
                             {"spheres", x.fetch.spheres},
                             {"answered", x.fetch.answered},
                             {"bytes", x.fetch.bytes},
                             {"T_ref_robot", x.T_ref_robot ? daemon::transform_json(*x.T_ref_robot) : json(nullptr)}});
    std::cout << j.dump(1) << std::endl;
  }
  if (missing.empty()) return kExitOk;
  std::fprintf(stderr, "frame export: warning: partial export: %zu of %zu robots in %s; missing: %s%s\n",
               all.size() - missing.size(), all.size(), e.out.c_str(), join(missing).c_str(),
               e.allow_partial ? " (--allow-partial)" : "");
  if (e.allow_partial) return kExitOk;
  // Heard but not linked by any result is "no overlap (yet)"; a silent robot is a fault.
  return only_unlinked ? kExitNoOverlap : kExitRuntime;
}

}  // namespace

void add_swarm_commands(CLI::App& app, Status& status) {
  auto peers_opt = std::make_shared<NetOptions>();
  auto* peers = app.add_subcommand("peers", network_command_help("peers"));
  add_net_options(peers, *peers_opt);
  peers->callback([&status, peers_opt, peers] {
    status.exit_code = run_guarded("peers", [&] { return run_peers(*peers_opt, peers); });
  });

  auto results_opt = std::make_shared<NetOptions>();
  auto* results = app.add_subcommand("results", network_command_help("results"));
  add_net_options(results, *results_opt);
  results->callback([&status, results_opt, results] {
    status.exit_code = run_guarded("results", [&] { return run_results(*results_opt, results); });
  });

  auto export_net = std::make_shared<NetOptions>();
  auto export_opt = std::make_shared<ExportOptions>();
  auto* exp = app.add_subcommand("export", network_command_help("export"));
  exp->add_option("output", export_opt->out, "Output .pcd (binary)")->required();
  add_net_options(exp, *export_net);
  exp->add_option("--frame", export_opt->reference, "Reference robot (default: the best-connected one)");
  exp->add_option("--radius", export_opt->radius, "Sphere radius of the map requests (m)")->capture_default_str();
  exp->add_option("--voxel", export_opt->voxel, "Voxel of the merged map (m)")->capture_default_str();
  exp->add_option("--timeout", export_opt->timeout, "Timeout of one sphere request (s)")->capture_default_str();
  exp->add_option("--png", export_opt->png,
                  "Also write a top-down PNG: before (own frames) | after (merged) | the overlap zoomed in");
  exp->add_option("--label", export_opt->labels, "ROBOT=TEXT: what the PNG's legend says of a robot, e.g. robot1=vlp16");
  exp->add_flag("--allow-partial", export_opt->allow_partial,
                "Exit 0 even when a robot the swarm knows of (heard, named by a result or in swarm.robots) is not in "
                "the merged map");
  exp->callback([&status, export_net, export_opt, exp] {
    status.exit_code = run_guarded("export", [&] { return run_export(*export_net, *export_opt, exp); });
  });
}

}  // namespace frame::cli
