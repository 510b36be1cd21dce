// One robot's configuration: the YAML file `framed --config FILE` (and `frame merge
// --config FILE`) reads. Strict: an unknown key or a bad value is an error that names the
// file, the key and the reason. The built-in defaults equal config/defaults.yaml (tested)
// and are documented in config/SCHEMA.md.
#pragma once

#include "core/pipeline/merge.hpp"
#include "transport/transport.hpp"

#include <stdexcept>
#include <string>

namespace frame {

// "FILE: KEY: REASON" — what went wrong and where.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& file, const std::string& key, const std::string& reason);
  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string file_, key_, reason_;
};

// Where keyframes come from.
struct InputConfig {
  std::string source = "api";  // "replay" | "dds" | "api"
  // replay: a sequence directory (core/io/sequence.hpp) played at `rate_hz` keyframes/s.
  std::string sequence;
  double rate_hz = 2.0;
  size_t first = 0;            // keyframe range [first, last) of the sequence
  size_t last = SIZE_MAX;      // "end" in YAML
  // dds: the topic frame/keyframes, filtered by this robot's id.
};

// The daemon's own behaviour (what is not the merge engine's).
struct DaemonParams {
  double map_voxel_m = 0.1;           // voxel of the accumulated own map
  int batch_size = 10;                // keyframe descriptors a DescriptorBatch carries
  double batch_period_s = 1.0;        // a partial batch is flushed after this long
  double status_period_s = 1.0;       // heartbeat period
  double peer_timeout_s = 10.0;       // no status for this long: the peer is lost
  int min_keyframes = 5;              // both sides need this many before a first merge
  double remerge_growth = 0.25;       // merge again when a map grew by this fraction
  double submap_timeout_s = 2.0;      // one attempt of a sphere request
  int submap_retries = 2;             // attempts after the first
  int submap_max_points = 200000;     // a reply is bounded: larger spheres are thinned
  double submap_voxel_m = 0.0;        // replies are thinned to this voxel; 0 = sphere.voxel_m
                                      // (the requester downsamples to it anyway)
  bool compose = true;                // publish results composed through a third robot
  // Merge bookkeeping timers (PeerPolicy).
  double retry_unanswered_s = 10.0;   // a merge whose peer answered no sphere is retried after
  double refresh_s = 10.0;            // with no merged result yet, merge again after this long
  // Bounded work.
  int merge_workers = 2;              // merges run at once, each with another peer: a silent
                                      // peer holds one worker, not every merge
  double max_sphere_radius_m = 30.0;  // a sphere request's radius is clamped to this (m):
                                      // the merge asks for r = 10 and refine_r = 25 m
  int sphere_queue_per_requester = 4; // sphere requests queued a requester (oldest dropped)
};


struct DaemonConfig {
  std::string robot_id = "robot";
  transport::TransportConfig transport;  // backend, domain_id, interfaces, peers, ...
  InputConfig input;
  DaemonParams daemon;
  MergeConfig merge;                     // descriptor, candidates, sphere, coarse, gicp, verify
  std::string state_dir;                 // empty: no persisted state
  std::string log_level = "info";        // trace debug info warn error critical off
};

// Parses a YAML document. `file` names it in errors. Relative paths in it (input.sequence,
// state_dir) are resolved against `base_dir` when that is not empty.
DaemonConfig parse_config(const std::string& yaml, const std::string& file,
                          const std::string& base_dir = "");

// Reads and parses a file; relative paths resolve against the file's directory.
DaemonConfig load_config(const std::string& path);

// The merge engine's part only (what `frame merge --config FILE` uses). The file may be a
// full robot config: only `descriptor`, `candidates`, `sphere`, `coarse`, `gicp` and
// `verify` are taken, but every key is still checked.
MergeConfig load_merge_config(const std::string& path);

// The YAML text of a config, every key written (round-trips through parse_config).
std::string to_yaml(const DaemonConfig& config);

// Field-by-field equality (used to test that defaults.yaml equals the built-in defaults).
bool same_config(const DaemonConfig& a, const DaemonConfig& b, std::string* first_difference);

}  // namespace frame
