// `frame merge` and `frame describe`: the offline merge of two recorded sequences, and the
// descriptor set of one, for inspection.
#include "daemon/commands.hpp"

#include "config/config.hpp"
#include "core/common/thread_policy.hpp"
#include "core/io/exit_codes.hpp"
#include "core/io/sequence.hpp"
#include "core/pipeline/offline.hpp"
#include "daemon/decision_json.hpp"
#include "daemon/sphere_server.hpp"
#include "daemon/transform_json.hpp"
#include "transport/submap_codec.hpp"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <chrono>
#include <filesystem>
#include <future>
#include <iostream>
#include <mutex>
#include <optional>

namespace frame::cli {

namespace {

using json = nlohmann::json;

struct Range {
  size_t first = 0, last = SIZE_MAX;
};

// "A:B" (B exclusive, either side may be empty) -> Range; throws InputError.
Range parse_range(const std::string& s, const std::string& option) {
  Range r;
  if (s.empty()) return r;
  const auto colon = s.find(':');
  try {
    if (colon == std::string::npos) throw std::invalid_argument("no colon");
    if (colon > 0) r.first = std::stoul(s.substr(0, colon));
    if (colon + 1 < s.size()) r.last = std::stoul(s.substr(colon + 1));
  } catch (const std::exception&) {
    throw InputError(option + ": expected FIRST:LAST (scan indices, LAST exclusive), got \"" + s + "\"");
  }
  if (r.first >= r.last) throw InputError(option + ": FIRST must be smaller than LAST in \"" + s + "\"");
  return r;
}

// The frame of a robot that starts where its first keyframe is: gravity-aligned, with the
// first keyframe's position and heading, as a LIO SLAM's map frame is.
Pose anchor_of(const Sequence& seq, const Range& range) {
  return leveled_frame(seq.poses.at(std::min(range.first, seq.size() - 1))).inverse();
}

// A robot side built from a sequence. A side with no usable scan (every scan unreadable,
// empty, all-NaN or all-Inf, or a range that selects none) is bad input: the error names
// the sequence and the first scan skipped and why, so that it is never taken for "no overlap".
RobotMap build_side(const Sequence& seq, const DescriptorBackend& backend, const BuildOptions& opt,
                    BuildStats* stats) {
  std::mutex mutex;
  size_t first_bad = SIZE_MAX;
  std::string first_error;
  const ScanSource scan = [&](size_t k) {
    try {
      return load_scan(seq, k);
    } catch (const InputError& e) {
      const std::lock_guard<std::mutex> lock(mutex);
      if (k < first_bad) first_bad = k, first_error = e.what();
      throw;
    }
  };
  const std::optional<SensorInfo> sensor = seq.has_sensor_yaml ? std::optional(seq.sensor) : std::nullopt;
  RobotMap robot = build_robot_map(scan, seq.poses, sensor, backend, opt, stats);
  if (robot.keyframes.empty() || robot.map.size() == 0) {
    std::string why = seq.dir + ": no usable scan in the selected range";
    if (stats && stats->skipped_scans > 0) why += " (" + std::to_string(stats->skipped_scans) + " skipped; first: " + first_error + ")";
    throw InputError(why);
  }
  return robot;
}

struct MergeOptions {
  std::string own, peer, config, out;
  std::string own_range, peer_range;
  bool anchor = false;
  double radius = 0.0;
  std::string log_level = "warn";
};

int run_merge(const MergeOptions& o) {
  MergeConfig config;
  if (!o.config.empty()) config = load_merge_config(o.config);
  if (o.radius > 0) config.sphere.r = o.radius;
  const auto backend = make_descriptor_backend(config.descriptor);

  const Range own_range = parse_range(o.own_range, "--own-range");
  const Range peer_range = parse_range(o.peer_range, "--peer-range");
  const Sequence own_seq = open_sequence(o.own);
  const Sequence peer_seq = o.peer == o.own ? own_seq : open_sequence(o.peer);

  BuildOptions own_opt, peer_opt;
  own_opt.first = own_range.first, own_opt.last = own_range.last;
  peer_opt.first = peer_range.first, peer_opt.last = peer_range.last;
  if (o.anchor) {
    own_opt.reframe = anchor_of(own_seq, own_range);
    peer_opt.reframe = anchor_of(peer_seq, peer_range);
  }
  BuildStats own_stats, peer_stats;
  // The two robots load at once, each in its own block pipeline (its own OpenMP team): one
  // robot's serial voxel insertion, and its pipeline's first and last blocks where only one
  // thread works, overlap the other's reading and describing. Each map is built in its own
  // scan order whatever the interleaving, so the maps and descriptors are those of loading
  // one after the other. Own's error, when both sides are bad, is the one reported. A run
  // held to one thread (OMP_NUM_THREADS=1: a SLAM wants the other cores) loads one side
  // after the other on that thread: the peer's build is deferred to peer_future.get().
  const auto t_load = std::chrono::steady_clock::now();
  const std::launch peer_launch = threads_or_default(peer_opt.threads) > 1 ? std::launch::async : std::launch::deferred;
  std::future<RobotMap> peer_future =
      std::async(peer_launch, [&] { return build_side(peer_seq, *backend, peer_opt, &peer_stats); });
  std::optional<RobotMap> own_built;
  try {
    own_built = build_side(own_seq, *backend, own_opt, &own_stats);
  } catch (...) {
    // A running peer build ends before own's error leaves (it uses this frame's locals); a
    // deferred one never starts.
    if (peer_launch == std::launch::async) peer_future.wait();
    throw;
  }
  const RobotMap own = std::move(*own_built);
  const RobotMap peer = peer_future.get();
  const double load_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_load).count();

  // Bytes as the peer's daemon would send them: its replies thinned and coded, the descriptors
  // as broadcast (daemon/sphere_server.hpp, transport/submap_codec.hpp).
  size_t submap_bytes = 0;
  const MergeOutcome m = merge_maps(own, peer.keyframes, daemon::counted_peer(peer, daemon::reply_params(config), &submap_bytes), *backend, config);

  json j;
  j["status"] = to_string(m.status);
  j["T_own_peer"] = daemon::transform_json(m.T_own_peer);
  j["match"] = {{"own_scan", m.match.own_keyframe}, {"peer_scan", m.match.peer_keyframe},
                {"descriptor_distance", m.match.descriptor_distance}, {"yaw_deg", m.match.yaw_deg}};
  // inlier_ratio: over the common volume of the two spheres (Quality::common_inlier_ratio).
  j["quality"] = {{"fitness", m.quality.fitness}, {"rmse_m", m.quality.rmse_m},
                  {"inlier_ratio", m.quality.common_inlier_ratio}, {"gicp_inlier_ratio", m.quality.gicp_inlier_ratio},
                  {"min_eigenvalue", m.quality.min_eigenvalue}, {"surface_rms_m", m.quality.surface_rms_m},
                  {"path_collisions", m.quality.path_collisions}};
  j["timing_ms"] = {{"load", load_ms},
                    {"descriptors", own_stats.descriptors_ms + peer_stats.descriptors_ms},
                    {"query", m.timing.query_ms}, {"registration", m.timing.registration_ms},
                    {"merge_total", m.timing.total_ms}};
  j["points"] = {{"own_map", own.map.size()}, {"peer_map", peer.map.size()},
                 {"own_sphere", m.own_sphere_points}, {"peer_sphere", m.peer_sphere_points}};
  j["bytes"] = {{"descriptors", transport::descriptor_wire_bytes(peer.keyframes)}, {"submap", submap_bytes}};
  j["candidates_tried"] = m.candidates_tried;
  j["reason"] = describe(m.decision);
  j["decision"] = daemon::decision_json(m.decision);
  j["refinement"] = {{"fits", m.refinement.fits}, {"used", m.refinement.used},
                     {"spread_m", m.refinement.spread_m}, {"spread_deg", m.refinement.spread_deg}};
  j["skipped_scans"] = own_stats.skipped_scans + peer_stats.skipped_scans;
  const std::string text = j.dump(2);

  if (!o.out.empty()) {
    std::filesystem::create_directories(o.out);
    Cloud merged = own.map.points();
    if (m.status == MergeStatus::Merged) {
      const Eigen::Matrix3f R = m.T_own_peer.linear().cast<float>();
      const Eigen::Vector3f t = m.T_own_peer.translation().cast<float>();
      for (const auto& p : peer.map.points()) merged.emplace_back(R * p + t);
    }
    // Only the merged map is a merge: with no overlap the own map is written alone.
    save_pcd_atomic(o.out + "/merged.pcd", merged);
    write_file_atomic(o.out + "/result.json", text + "\n");
  }
  std::cout << text << std::endl;
  return m.status == MergeStatus::Merged ? kExitOk : kExitNoOverlap;
}

struct DescribeOptions {
  std::string sequence, out, config, range;
};

int run_describe(const DescribeOptions& o) {
  MergeConfig config;
  if (!o.config.empty()) config = load_merge_config(o.config);
  const auto backend = make_descriptor_backend(config.descriptor);
  const Sequence seq = open_sequence(o.sequence);
  BuildOptions opt;
  const Range r = parse_range(o.range, "--range");
  opt.first = r.first, opt.last = r.last;
  BuildStats st;
  const RobotMap robot = build_side(seq, *backend, opt, &st);
  json j;
  j["backend"] = backend->name();
  j["q_size"] = backend->q_size();
  j["w_size"] = backend->w_size();
  j["sequence"] = o.sequence;
  j["descriptors_ms"] = st.descriptors_ms;
  j["keyframes"] = json::array();
  for (const auto& kf : robot.keyframes) {
    j["keyframes"].push_back({{"keyframe", kf.keyframe}, {"pose", daemon::transform_json(kf.T_map_sensor)},
                              {"q", kf.d.q}, {"w", kf.d.w}});
  }
  const std::string text = j.dump();
  if (o.out.empty()) std::cout << text << std::endl;
  else write_file_atomic(o.out, text + "\n");
  return kExitOk;
}

// Bad input is kExitBadInput with the message on stderr; anything else is a runtime fault.
template <class F>
int guarded(F&& f) {
  try {
    return f();
  } catch (const InputError& e) {
    std::cerr << "frame: error: " << e.what() << std::endl;
    return kExitBadInput;
  } catch (const ConfigError& e) {
    std::cerr << "frame: error: " << e.what() << std::endl;
    return kExitBadInput;
  } catch (const std::invalid_argument& e) {
    std::cerr << "frame: error: " << e.what() << std::endl;
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "frame: internal error: " << e.what() << std::endl;
    return kExitRuntime;
  }
}

void set_log_level(const std::string& level) { spdlog::set_level(spdlog::level::from_str(level)); }

}  // namespace

void add_merge_commands(CLI::App& app, Status& status) {
  auto mo = std::make_shared<MergeOptions>();
  CLI::App* merge = app.add_subcommand(
      "merge", "Merge two recorded robot sequences; prints one JSON object (exit 0 merged, 3 no overlap, 2 bad input: "
      "a malformed file or a sequence with no usable scan, 1 runtime fault)");
  merge->add_option("own", mo->own, "Own sequence directory (poses.txt + velodyne/ or scans/)")->required();
  merge->add_option("peer", mo->peer, "Peer sequence directory")->required();
  merge->add_option("--config", mo->config, "YAML config (its descriptor/candidates/sphere/coarse/gicp/verify sections)");
  merge->add_option("--out", mo->out, "Directory for merged.pcd (own + T*peer) and result.json, written atomically");
  merge->add_option("--radius", mo->radius, "Sphere radius r in metres (overrides the config)");
  merge->add_option("--own-range", mo->own_range, "Use scans FIRST:LAST of the own sequence (LAST exclusive)");
  merge->add_option("--peer-range", mo->peer_range, "Use scans FIRST:LAST of the peer sequence (LAST exclusive)");
  merge->add_flag("--anchor-first", mo->anchor,
                  "Re-express each robot's poses in the gravity-aligned frame of its first scan, as a LIO SLAM would");
  merge->add_option("--log-level", mo->log_level, "trace, debug, info, warn, error")->capture_default_str();
  merge->callback([mo, &status] {
    set_log_level(mo->log_level);
    status.exit_code = guarded([&] { return run_merge(*mo); });
  });

  auto d = std::make_shared<DescribeOptions>();
  CLI::App* describe = app.add_subcommand("describe", "Compute the descriptor set (q, w, pose) of a sequence as JSON (exit 0 ok, 2 bad input: a malformed file "
      "or no usable scan, 1 runtime fault)");
  describe->add_option("sequence", d->sequence, "Sequence directory")->required();
  describe->add_option("--out", d->out, "Write the JSON here (atomically) instead of stdout");
  describe->add_option("--config", d->config, "YAML config (its descriptor section)");
  describe->add_option("--range", d->range, "Use scans FIRST:LAST (LAST exclusive)");
  describe->callback([d, &status] { status.exit_code = guarded([&] { return run_describe(*d); }); });
}

}  // namespace frame::cli
