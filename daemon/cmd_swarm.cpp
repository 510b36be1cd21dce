// `frame peers`, `frame results`, `frame export`: read a running swarm over DDS as one more
// participant (daemon/swarm_view.hpp). The participant binds to loopback unless --config
// names a robot config whose network section says otherwise.
#include "daemon/commands.hpp"

#include "config/config.hpp"
#include "core/io/sequence.hpp"
#include "core/submap/voxel.hpp"
#include "daemon/swarm_view.hpp"
#include "daemon/topdown_png.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <memory>
#include <thread>

namespace frame::cli {

namespace {

using daemon::SwarmView;
using json = nlohmann::json;

struct NetOptions {
  std::string config;
  int domain = 0;
  std::string backend = "fastdds";
  double wait_s = 3.0;
  bool json_out = false;
};

void add_net_options(CLI::App* cmd, NetOptions& o) {
  cmd->add_option("--config,-c", o.config, "Take the network section (backend, domain, interfaces, peers) "
                                           "from this robot config");
  cmd->add_option("--domain", o.domain, "DDS domain id (when no --config)")->capture_default_str()->check(CLI::Range(0, 232));
  cmd->add_option("--backend", o.backend, "fastdds | cyclonedds (when no --config)")->capture_default_str();
  cmd->add_option("--wait", o.wait_s, "Seconds to listen before answering")->capture_default_str();
  cmd->add_flag("--json", o.json_out, "Print JSON instead of a table");
}

transport::TransportConfig transport_config(const NetOptions& o, CLI::App* cmd) {
  transport::TransportConfig t;
  if (!o.config.empty()) {
    t = load_config(o.config).transport;
    if (cmd->count("--domain")) t.domain_id = o.domain;
    if (cmd->count("--backend")) t.backend = o.backend;
  } else {
    t.domain_id = o.domain;
    t.backend = o.backend;
  }
  t.subscribe_keyframes = false;
  return t;
}

std::unique_ptr<SwarmView> listen(const NetOptions& o, CLI::App* cmd) {
  auto view = std::make_unique<SwarmView>(transport_config(o, cmd));
  view->start();
  std::this_thread::sleep_for(std::chrono::duration<double>(o.wait_s));
  return view;
}

double yaw_deg(const Pose& T) { return std::atan2(T.linear()(1, 0), T.linear()(0, 0)) * 180.0 / M_PI; }

// Runs a command body, mapping errors onto the exit codes of commands.hpp.
template <class F>
void guarded(Status& status, F f) {
  try {
    status.exit_code = f();
  } catch (const ConfigError& e) {
    spdlog::error("{}", e.what());
    status.exit_code = 2;
  } catch (const InputError& e) {
    spdlog::error("{}", e.what());
    status.exit_code = 2;
  } catch (const std::invalid_argument& e) {
    spdlog::error("{}", e.what());
    status.exit_code = 2;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    status.exit_code = 1;
  }
}

int run_peers(const NetOptions& o, CLI::App* cmd) {
  auto view = listen(o, cmd);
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
  else if (robots.empty()) std::printf("(no robot heard in %.1f s on domain %d)\n", o.wait_s, o.domain);
  return 0;
}

int run_results(const NetOptions& o, CLI::App* cmd) {
  auto view = listen(o, cmd);
  const auto results = view->results();
  json out = json::array();
  if (!o.json_out)
    std::printf("%-12s %-12s %-10s %9s %9s %8s %8s %7s %7s %6s  %s\n", "ROBOT", "<- PEER", "STATUS", "TX", "TY", "TZ",
                "YAW_DEG", "RMSE_M", "INLIERS", "KF", "VIA");
  for (const auto& r : results) {
    const Pose T = daemon::from_pose12(r.T_own_peer);
    if (o.json_out) {
      out.push_back({{"robot", r.robot_id}, {"peer", r.peer_id}, {"status", r.status}, {"T_own_peer", r.T_own_peer},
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
  else if (results.empty()) std::printf("(no merge result heard in %.1f s)\n", o.wait_s);
  return 0;
}

struct ExportOptions {
  std::string out;
  std::string reference;
  double radius = 20.0;
  double voxel = 0.1;
  double timeout = 3.0;
  std::string png;
};

int run_export(const NetOptions& o, const ExportOptions& e, CLI::App* cmd) {
  auto view = listen(o, cmd);
  const std::string ref = e.reference.empty() ? view->default_reference() : e.reference;
  if (ref.empty()) throw std::runtime_error("no robot heard: nothing to export");
  const auto frames = view->frames_from(ref);
  const auto robots = view->robots();
  VoxelMap merged(e.voxel);
  daemon::Panel before, after;
  size_t i = 0, total_bytes = 0;
  for (const auto& [id, r] : robots) {
    const auto colour = daemon::robot_colour(i++);
    SwarmView::FetchStats st;
    const Cloud own_frame = view->fetch_map(id, e.radius, e.voxel, e.timeout, &st);
    total_bytes += st.bytes;
    before.layers.push_back({own_frame, colour});
    auto f = frames.find(id);
    if (f == frames.end()) {
      spdlog::warn("{}: no transform to {}'s frame yet; left out of the merged map", id, ref);
      std::fprintf(stderr, "%-12s %8zu points  %d/%d spheres  NOT MERGED (no result links it to %s)\n", id.c_str(),
                   own_frame.size(), st.answered, st.spheres, ref.c_str());
      continue;
    }
    Cloud moved;
    moved.reserve(own_frame.size());
    const Eigen::Matrix3f R = f->second.linear().cast<float>();
    const Eigen::Vector3f t = f->second.translation().cast<float>();
    for (const auto& p : own_frame) moved.emplace_back(R * p + t);
    merged.insert(moved);
    after.layers.push_back({std::move(moved), colour});
    std::fprintf(stderr, "%-12s %8zu points  %d/%d spheres  %s\n", id.c_str(), own_frame.size(), st.answered,
                 st.spheres, id == ref ? "reference frame" : "merged");
  }
  const Cloud points = merged.points();
  if (points.empty()) throw std::runtime_error("no map points received (are the daemons answering?)");
  save_pcd_atomic(e.out, points);
  std::fprintf(stderr, "wrote %s: %zu points in %s's frame (%zu KiB of spheres)\n", e.out.c_str(), points.size(),
               ref.c_str(), total_bytes / 1024);
  if (!e.png.empty()) {
    daemon::write_topdown_png(e.png, {before, after});
    std::fprintf(stderr, "wrote %s: left, every map in its own frame (before); right, merged (after)\n",
                 e.png.c_str());
  }
  return 0;
}

}  // namespace

void add_swarm_commands(CLI::App& app, Status& status) {
  auto peers_opt = std::make_shared<NetOptions>();
  auto* peers = app.add_subcommand("peers", "List the robots of a running swarm (their heartbeats)");
  add_net_options(peers, *peers_opt);
  peers->callback([&status, peers_opt, peers] { guarded(status, [&] { return run_peers(*peers_opt, peers); }); });

  auto results_opt = std::make_shared<NetOptions>();
  auto* results = app.add_subcommand("results", "List the merge results (T12) the swarm has published");
  add_net_options(results, *results_opt);
  results->callback(
      [&status, results_opt, results] { guarded(status, [&] { return run_results(*results_opt, results); }); });

  auto export_net = std::make_shared<NetOptions>();
  auto export_opt = std::make_shared<ExportOptions>();
  auto* exp = app.add_subcommand("export", "Fetch every robot's map as spheres and write the merged map (PCD)");
  exp->add_option("output", export_opt->out, "Output .pcd (binary)")->required();
  add_net_options(exp, *export_net);
  exp->add_option("--frame", export_opt->reference, "Reference robot (default: the best-connected one)");
  exp->add_option("--radius", export_opt->radius, "Sphere radius of the map requests (m)")->capture_default_str();
  exp->add_option("--voxel", export_opt->voxel, "Voxel of the merged map (m)")->capture_default_str();
  exp->add_option("--timeout", export_opt->timeout, "Timeout of one sphere request (s)")->capture_default_str();
  exp->add_option("--png", export_opt->png, "Also write a top-down PNG: before (own frames) | after (merged)");
  exp->callback([&status, export_net, export_opt, exp] {
    guarded(status, [&] { return run_export(*export_net, *export_opt, exp); });
  });
}

}  // namespace frame::cli
