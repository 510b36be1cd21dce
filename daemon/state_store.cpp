#include "daemon/state_store.hpp"

#include "core/common/pose_check.hpp"
#include "daemon/message_json.hpp"
#include "daemon/peers.hpp"
#include "transport/validate.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace frame::daemon {

namespace fs = std::filesystem;

namespace {

constexpr char kMagic[8] = {'F', 'R', 'A', 'M', 'E', 'K', 'F', '\0'};
// results.json holds a few KiB a merge; a file beyond this is not one the daemon wrote, and
// reading it would take the memory the robot needs.
constexpr uintmax_t kMaxResultsBytes = 256u << 20;
// Bytes of one keyframe in the payload besides q and w: i32 index + 12 f64 pose.
constexpr uint64_t kKeyframeFixedBytes = 4 + 12 * 8;
constexpr uint64_t kPointBytes = 3 * 4;

// ---- little-endian encoding --------------------------------------------------------

template <typename T>
void put(std::string& out, T v) {
  static_assert(std::is_trivially_copyable<T>::value, "plain values only");
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
#if __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
  std::reverse(b, b + sizeof(T));
#endif
  out.append(b, sizeof(T));
}

void put_string(std::string& out, const std::string& s) {
  put<uint16_t>(out, static_cast<uint16_t>(s.size()));
  out.append(s);
}

// A cursor over bytes that never reads past the end: every get reports failure instead.
class Reader {
 public:
  Reader(const char* data, size_t n) : p_(data), end_(data + n) {}
  size_t left() const { return static_cast<size_t>(end_ - p_); }
  const char* pos() const { return p_; }
  template <typename T>
  bool get(T* v) {
    if (left() < sizeof(T)) return false;
    char b[sizeof(T)];
    std::memcpy(b, p_, sizeof(T));
#if __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
    std::reverse(b, b + sizeof(T));
#endif
    std::memcpy(v, b, sizeof(T));
    p_ += sizeof(T);
    return true;
  }
  bool get_string(std::string* s, size_t max_len) {
    uint16_t n = 0;
    if (!get(&n) || n > max_len || left() < n) return false;
    s->assign(p_, n);
    p_ += n;
    return true;
  }

 private:
  const char* p_;
  const char* end_;
};

std::string utc_stamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y%m%dT%H%M%SZ", &tm);
  return b;
}

// Moves a rejected file out of the way, under a name that says why and when; a second
// rejection in the same second gets a suffix instead of overwriting the first.
std::string move_aside(const std::string& path) {
  const std::string base = path + ".corrupt-" + utc_stamp();
  std::string to = base;
  for (int i = 1; fs::exists(to); ++i) to = base + "-" + std::to_string(i);
  std::error_code ec;
  fs::rename(path, to, ec);
  if (ec) {
    // Cannot rename (read-only directory): never trust it, and say so.
    return "";
  }
  return to;
}

LoadReport reject(LoadReport r, LoadProblem problem, std::string detail) {
  r.status = LoadStatus::moved_aside;
  r.problem = problem;
  r.detail = std::move(detail);
  r.moved_to = move_aside(r.file);
  if (r.moved_to.empty()) r.detail += " (could not move it aside; it is ignored)";
  return r;
}

// Reads a whole file whose size is known first, so that what is allocated is what exists.
bool read_file(const std::string& path, uintmax_t max_bytes, std::string* out, std::string* why) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    *why = std::strerror(errno);
    return false;
  }
  struct stat st{};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    *why = "not a regular file";
    return false;
  }
  if (static_cast<uintmax_t>(st.st_size) > max_bytes) {
    ::close(fd);
    *why = std::to_string(st.st_size) + " bytes is more than the " + std::to_string(max_bytes) + " accepted";
    return false;
  }
  try {
    out->resize(static_cast<size_t>(st.st_size));
  } catch (const std::exception&) {  // bad_alloc / length_error: more than this machine holds
    ::close(fd);
    *why = std::to_string(st.st_size) + " bytes do not fit in memory";
    return false;
  }
  size_t got = 0;
  while (got < out->size()) {
    const ssize_t n = ::read(fd, &(*out)[got], out->size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    got += static_cast<size_t>(n);
  }
  ::close(fd);
  out->resize(got);  // shrunk under us: the checks below see the short file
  return true;
}

bool valid_robot_id(const std::string& s) {
  if (s.empty() || s.size() > kMaxIdLength) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  return true;
}

enum class ResultStatus { merged, no_overlap, composed };
std::optional<ResultStatus> parse_status(const std::string& s) {
  if (s == "merged") return ResultStatus::merged;
  if (s == "no_overlap") return ResultStatus::no_overlap;
  if (s == "composed") return ResultStatus::composed;
  return std::nullopt;
}

// ---- results.json fields -----------------------------------------------------------

bool get_finite(const nlohmann::json& j, const char* key, double* v, std::string* why) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_number()) {
    *why = std::string(key) + (it != j.end() && it->is_null() ? " is not finite" : " is missing or not a number");
    return false;
  }
  *v = it->get<double>();
  if (!std::isfinite(*v)) {
    *why = std::string(key) + " is not finite";
    return false;
  }
  return true;
}

bool get_count(const nlohmann::json& j, const char* key, uint64_t* v, std::string* why) {
  auto it = j.find(key);
  if (it == j.end() || !(it->is_number_unsigned() || (it->is_number_integer() && it->get<int64_t>() >= 0))) {
    *why = std::string(key) + " is not a count";
    return false;
  }
  *v = it->get<uint64_t>();
  return true;
}

bool get_text(const nlohmann::json& j, const char* key, std::string* v, std::string* why) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_string()) {
    *why = std::string(key) + " is missing or not a string";
    return false;
  }
  *v = it->get<std::string>();
  return true;
}

// One entry of "results", or why it is dropped. Its fields are the message's
// (daemon/message_json.hpp); files written before that named robot_id and peer_id "robot"
// and "peer", and held T_own_peer as a flat 12-number list: both still read.
bool parse_result(const nlohmann::json& e, const std::string& robot_id, transport::MergeResultMsg* r,
                  std::string* why) {
  static const std::vector<std::pair<std::string, std::string>> kOldKeys = {{"robot_id", "robot"}, {"peer_id", "peer"}};
  if (!message_from_json(e, r, why, kOldKeys)) return false;
  if (r->robot_id != robot_id) return *why = "a result of robot \"" + r->robot_id + "\", not of this robot", false;
  if (!valid_robot_id(r->peer_id) || r->peer_id == robot_id) return *why = "the peer id is not a valid other robot", false;
  if (!parse_status(r->status)) return *why = "unknown status \"" + r->status + "\"", false;
  // What a peer would check before storing it, since it is published again.
  if (auto v = transport::validate(*r)) return *why = transport::describe(*v), false;
  return true;
}

// One entry of "merges" (the history: what is reported, not what is published).
bool parse_record(const nlohmann::json& e, const std::string& robot_id, MergeRecord* r, std::string* why) {
  if (!e.is_object()) return *why = "not an object", false;
  if (!get_text(e, "peer", &r->result.peer_id, why) || !get_text(e, "status", &r->result.status, why) ||
      !get_text(e, "trigger", &r->trigger, why) || !get_text(e, "reason", &r->reason, why))
    return false;
  if (!valid_robot_id(r->result.peer_id)) return *why = "the peer id is not a valid robot id", false;
  if (!parse_status(r->result.status)) return *why = "unknown status \"" + r->result.status + "\"", false;
  r->result.robot_id = robot_id;
  auto pub = e.find("published");
  if (pub == e.end() || !pub->is_boolean()) return *why = "published is not a boolean", false;
  r->published = pub->get<bool>();
  uint64_t n[8];
  const char* counts[8] = {"descriptor_bytes", "submap_bytes", "own_keyframes", "peer_keyframes",
                           "own_map_points", "peer_map_points", "sphere_requests", "sphere_answered"};
  for (int i = 0; i < 8; ++i)
    if (!get_count(e, counts[i], &n[i], why)) return false;
  if (n[6] > uint64_t(std::numeric_limits<int>::max()) || n[7] > n[6])
    return *why = "sphere_answered / sphere_requests out of range", false;
  r->descriptor_bytes = n[0], r->submap_bytes = n[1], r->own_keyframes = n[2], r->peer_keyframes = n[3];
  r->own_map_points = n[4], r->peer_map_points = n[5];
  r->sphere_requests = static_cast<int>(n[6]), r->sphere_answered = static_cast<int>(n[7]);
  if (!get_finite(e, "latency_ms", &r->latency_ms, why) || !get_finite(e, "merge_ms", &r->merge_ms, why)) return false;
  if (r->latency_ms < 0 || r->merge_ms < 0) return *why = "a negative duration", false;
  // The event-to-T12 breakdown: absent from results.json files written before it existed.
  if (auto b = e.find("breakdown_ms"); b != e.end()) {
    if (!b->is_object()) return *why = "breakdown_ms is not an object", false;
    const std::pair<const char*, double*> phases[] = {
        {"discovery", &r->breakdown.discovery_ms}, {"descriptors", &r->breakdown.descriptors_ms},
        {"queue", &r->breakdown.queue_ms}, {"spheres", &r->breakdown.spheres_ms}, {"compute", &r->breakdown.compute_ms}};
    for (const auto& [key, out] : phases) {
      if (!get_finite(*b, key, out, why)) return false;
      if (*out < 0) return *why = std::string("breakdown_ms.") + key + " is negative", false;
    }
  }
  return true;
}

}  // namespace

const char* to_string(LoadStatus s) {
  switch (s) {
    case LoadStatus::absent: return "absent";
    case LoadStatus::loaded: return "loaded";
    case LoadStatus::moved_aside: return "moved_aside";
  }
  return "unknown";
}

const char* to_string(LoadProblem p) {
  switch (p) {
    case LoadProblem::none: return "none";
    case LoadProblem::truncated: return "truncated";
    case LoadProblem::bad_magic: return "bad_magic";
    case LoadProblem::bad_version: return "bad_version";
    case LoadProblem::bad_crc: return "bad_crc";
    case LoadProblem::other_robot: return "other_robot";
    case LoadProblem::other_backend: return "other_backend";
    case LoadProblem::other_voxel: return "other_voxel";
    case LoadProblem::bad_value: return "bad_value";
    case LoadProblem::bad_json: return "bad_json";
  }
  return "unknown";
}

uint32_t crc32_bytes(const void* data, size_t n, uint32_t crc) {
  static const auto table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  const auto* p = static_cast<const unsigned char*>(data);
  crc = ~crc;
  for (size_t i = 0; i < n; ++i) crc = table[(crc ^ p[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

// ---- atomic writes (core/io/atomic_file.hpp) -----------------------------------------

size_t remove_stale_temporaries(const std::string& dir) {
  size_t n = 0;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    for (const char* f : {kResultsFile, kSnapshotFile}) {
      const std::string prefix = std::string(f) + ".tmp.";
      if (name.compare(0, prefix.size(), prefix) == 0 && e.is_regular_file(ec)) {
        if (fs::remove(e.path(), ec)) ++n;
      }
    }
  }
  return n;
}

// ---- keyframes.bin -------------------------------------------------------------------

std::string descriptor_identity(const std::string& backend_name, const DescriptorConfig& c) {
  std::ostringstream o;
  o << backend_name << " sectors=" << c.sectors << " rows=" << c.rows << " band_deg=" << c.band_deg
    << " band_floor_deg=" << c.band_floor_deg << " range_m=" << c.min_range_m << ".." << c.max_range_m;
  return o.str();
}

std::string encode_snapshot(const Snapshot& s) {
  if (s.robot_id.size() > kMaxIdLength || s.backend.size() > kMaxBackendLength)
    throw std::invalid_argument("snapshot: robot id or descriptor identity too long");
  const uint32_t q_dim = s.keyframes.empty() ? 0 : static_cast<uint32_t>(s.keyframes[0].d.q.size());
  const uint32_t w_dim = s.keyframes.empty() ? 0 : static_cast<uint32_t>(s.keyframes[0].d.w.size());
  if (q_dim > kMaxDescriptorDim || w_dim > kMaxDescriptorDim)
    throw std::invalid_argument("snapshot: descriptor larger than " + std::to_string(kMaxDescriptorDim));
  std::string payload;
  payload.reserve(s.keyframes.size() * (kKeyframeFixedBytes + 4 * (q_dim + w_dim)) + s.map_points.size() * kPointBytes);
  for (size_t k = 0; k < s.keyframes.size(); ++k) {
    const KeyframeDescriptor& kd = s.keyframes[k];
    if (kd.keyframe != static_cast<int>(k)) throw std::invalid_argument("snapshot: keyframe " + std::to_string(k) + " has index " + std::to_string(kd.keyframe));
    if (kd.d.q.size() != q_dim || kd.d.w.size() != w_dim)
      throw std::invalid_argument("snapshot: keyframe " + std::to_string(k) + " has another q/w size");
    put<int32_t>(payload, kd.keyframe);
    for (double v : to_pose12(kd.T_map_sensor)) put<double>(payload, v);
    for (float v : kd.d.q) put<float>(payload, v);
    for (float v : kd.d.w) put<float>(payload, v);
  }
  for (const auto& p : s.map_points) {
    put<float>(payload, p.x());
    put<float>(payload, p.y());
    put<float>(payload, p.z());
  }
  std::string out(kMagic, sizeof kMagic);
  put<uint32_t>(out, kSnapshotVersion);
  put_string(out, s.robot_id);
  put_string(out, s.backend);
  put<uint32_t>(out, q_dim);
  put<uint32_t>(out, w_dim);
  put<double>(out, s.voxel_m);
  put<uint64_t>(out, s.keyframes.size());
  put<uint64_t>(out, s.map_points.size());
  put<uint8_t>(out, s.sensor ? 1 : 0);
  const SensorInfo si = s.sensor.value_or(SensorInfo{});
  put<int32_t>(out, si.beams);
  put<double>(out, si.vfov_min_deg);
  put<double>(out, si.vfov_max_deg);
  put<double>(out, si.max_range_m);
  put<uint8_t>(out, si.estimated ? 1 : 0);
  put<uint64_t>(out, payload.size());
  put<uint32_t>(out, crc32_bytes(payload.data(), payload.size()));
  put<uint32_t>(out, crc32_bytes(out.data(), out.size()));
  out += payload;
  return out;
}

void save_snapshot(const std::string& dir, const Snapshot& s) {
  write_file_atomic(dir + "/" + kSnapshotFile, encode_snapshot(s));
}

LoadReport load_snapshot(const std::string& dir, const std::string& robot_id, const std::string& backend_name,
                         double map_voxel_m, Snapshot* out) {
  *out = Snapshot{};
  LoadReport r;
  r.file = dir + "/" + kSnapshotFile;
  std::error_code ec;
  if (!fs::exists(r.file, ec)) return r;
  std::string bytes, why;
  // The largest snapshot the size fields can describe is bounded by the disk; the read is
  // bounded by the file's real size, which fstat gives before anything is allocated.
  if (!read_file(r.file, std::numeric_limits<uintmax_t>::max(), &bytes, &why))
    return reject(r, LoadProblem::bad_value, "cannot read: " + why);

  Reader in(bytes.data(), bytes.size());
  if (bytes.size() < sizeof kMagic) return reject(r, LoadProblem::truncated, "shorter than the magic");
  if (std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0) return reject(r, LoadProblem::bad_magic, "not a FRAME keyframe snapshot");
  char magic[sizeof kMagic];
  for (char& c : magic) in.get(&c);
  uint32_t version = 0;
  if (!in.get(&version)) return reject(r, LoadProblem::truncated, "the header is cut short");
  if (version != kSnapshotVersion)
    return reject(r, LoadProblem::bad_version, "format version " + std::to_string(version) + ", this build reads " +
                                                   std::to_string(kSnapshotVersion));
  Snapshot s;
  uint32_t q_dim = 0, w_dim = 0;
  uint64_t n_kf = 0, n_pts = 0, payload_bytes = 0;
  uint8_t has_sensor = 0, estimated = 0;
  SensorInfo si;
  uint32_t payload_crc = 0, header_crc = 0;
  bool ok = in.get_string(&s.robot_id, kMaxIdLength) && in.get_string(&s.backend, kMaxBackendLength) && in.get(&q_dim) &&
            in.get(&w_dim) && in.get(&s.voxel_m) && in.get(&n_kf) && in.get(&n_pts) && in.get(&has_sensor) &&
            in.get(&si.beams) && in.get(&si.vfov_min_deg) && in.get(&si.vfov_max_deg) && in.get(&si.max_range_m) &&
            in.get(&estimated) && in.get(&payload_bytes) && in.get(&payload_crc);
  const size_t header_len = static_cast<size_t>(in.pos() - bytes.data());
  ok = ok && in.get(&header_crc);
  // A string length byte may itself be damaged: one that runs past the end is a cut file.
  if (!ok) return reject(r, LoadProblem::truncated, "the header is cut short");
  if (crc32_bytes(bytes.data(), header_len) != header_crc) return reject(r, LoadProblem::bad_crc, "the header's CRC does not match");
  if (s.robot_id != robot_id) return reject(r, LoadProblem::other_robot, "written by robot \"" + s.robot_id + "\", this is \"" + robot_id + "\"");
  if (s.backend != backend_name)
    return reject(r, LoadProblem::other_backend, "descriptors of backend \"" + s.backend + "\", this daemon uses \"" + backend_name + "\"");
  if (!(std::isfinite(s.voxel_m) && std::abs(s.voxel_m - map_voxel_m) <= 1e-9 * map_voxel_m))
    return reject(r, LoadProblem::other_voxel, "a map of voxel " + std::to_string(s.voxel_m) + " m, the config says " + std::to_string(map_voxel_m) + " m");
  if (q_dim > kMaxDescriptorDim || w_dim > kMaxDescriptorDim || has_sensor > 1 || estimated > 1)
    return reject(r, LoadProblem::bad_value, "header values out of range");
  // Sizes, checked against what is really there before anything is allocated (the
  // products cannot overflow: each count is first bounded by the bytes left).
  const uint64_t left = in.left();
  const uint64_t kf_bytes = kKeyframeFixedBytes + 4ull * (q_dim + w_dim);
  if (n_kf > left / kf_bytes || n_pts > left / kPointBytes || payload_bytes != left)
    return reject(r, LoadProblem::truncated, "the header announces " + std::to_string(n_kf) + " keyframes and " +
                                                 std::to_string(n_pts) + " points, the file holds " + std::to_string(left) + " payload bytes");
  if (n_kf * kf_bytes + n_pts * kPointBytes != payload_bytes)
    return reject(r, LoadProblem::truncated, "payload size does not match the counts");
  if (crc32_bytes(in.pos(), left) != payload_crc) return reject(r, LoadProblem::bad_crc, "the payload's CRC does not match");

  s.keyframes.resize(n_kf);
  for (uint64_t k = 0; k < n_kf; ++k) {
    KeyframeDescriptor& kd = s.keyframes[k];
    int32_t index = 0;
    transport::Pose12 p{};
    in.get(&index);
    for (double& v : p) in.get(&v);
    kd.d.q.resize(q_dim);
    kd.d.w.resize(w_dim);
    for (float& v : kd.d.q) in.get(&v);
    for (float& v : kd.d.w) in.get(&v);
    if (index != static_cast<int64_t>(k))
      return reject(r, LoadProblem::bad_value, "keyframe " + std::to_string(k) + " has index " + std::to_string(index));
    kd.keyframe = index;
    kd.T_map_sensor = from_pose12(p);
    if (auto problem = pose_problem(kd.T_map_sensor))
      return reject(r, LoadProblem::bad_value, "keyframe " + std::to_string(k) + ": " + describe(*problem));
    for (float v : kd.d.q)
      if (!std::isfinite(v)) return reject(r, LoadProblem::bad_value, "keyframe " + std::to_string(k) + ": q is not finite");
    for (float v : kd.d.w)
      if (!std::isfinite(v)) return reject(r, LoadProblem::bad_value, "keyframe " + std::to_string(k) + ": w is not finite");
  }
  s.map_points.resize(n_pts);
  for (uint64_t i = 0; i < n_pts; ++i) {
    float x = 0, y = 0, z = 0;
    in.get(&x), in.get(&y), in.get(&z);
    s.map_points[i] = Eigen::Vector3f(x, y, z);
    if (!s.map_points[i].allFinite() || s.map_points[i].cwiseAbs().maxCoeff() > kMaxPointCoordinateM)
      return reject(r, LoadProblem::bad_value, "map point " + std::to_string(i) + " is not a plausible coordinate");
  }
  if (has_sensor) {
    si.estimated = estimated != 0;
    if (si.beams < 0 || si.beams > 4096 || !std::isfinite(si.vfov_min_deg) || !std::isfinite(si.vfov_max_deg) ||
        !(si.vfov_min_deg < si.vfov_max_deg) || std::abs(si.vfov_min_deg) > 90 || std::abs(si.vfov_max_deg) > 90 ||
        !(si.max_range_m > 0 && si.max_range_m < 1e5))
      return reject(r, LoadProblem::bad_value, "the sensor description is out of range");
    s.sensor = si;
  }
  *out = std::move(s);
  r.status = LoadStatus::loaded;
  return r;
}

// ---- results.json --------------------------------------------------------------------

LoadReport load_results(const std::string& dir, const std::string& robot_id,
                        std::vector<transport::MergeResultMsg>* results, std::vector<MergeRecord>* history) {
  results->clear();
  if (history) history->clear();
  LoadReport r;
  r.file = dir + "/" + kResultsFile;
  std::error_code ec;
  if (!fs::exists(r.file, ec)) return r;
  std::string text, why;
  if (!read_file(r.file, kMaxResultsBytes, &text, &why)) return reject(r, LoadProblem::bad_value, "cannot read: " + why);
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return reject(r, LoadProblem::bad_json, text.empty() ? "empty" : "not valid JSON");
  if (!j.is_object() || !j.contains("results") || !j["results"].is_array())
    return reject(r, LoadProblem::bad_json, "not the daemon's state (no \"results\" array)");
  if (!j.contains("robot_id") || !j["robot_id"].is_string())
    return reject(r, LoadProblem::bad_json, "no robot_id");
  if (j["robot_id"].get<std::string>() != robot_id)
    return reject(r, LoadProblem::other_robot, "written by robot \"" + j["robot_id"].get<std::string>() + "\", this is \"" + robot_id + "\"");
  std::vector<transport::MergeResultMsg> got;
  for (const auto& e : j["results"]) {
    transport::MergeResultMsg m;
    std::string reason;
    if (!parse_result(e, robot_id, &m, &reason)) {
      std::string peer = "?";
      for (const char* key : {"peer_id", "peer"})
        if (peer == "?" && e.is_object() && e.contains(key) && e[key].is_string()) peer = e[key].get<std::string>();
      r.dropped.push_back("result about " + peer + ": " + reason);
      continue;
    }
    bool dup = false;
    for (const auto& g : got) dup = dup || g.peer_id == m.peer_id;
    if (dup) {
      r.dropped.push_back("result about " + m.peer_id + ": a second result about the same peer");
      continue;
    }
    got.push_back(std::move(m));
  }
  if (history && j.contains("merges") && j["merges"].is_array()) {
    size_t i = 0;
    for (const auto& e : j["merges"]) {
      MergeRecord rec;
      std::string reason;
      if (parse_record(e, robot_id, &rec, &reason)) history->push_back(std::move(rec));
      else r.dropped.push_back("merge record " + std::to_string(i) + ": " + reason);
      ++i;
    }
  }
  *results = std::move(got);
  r.status = LoadStatus::loaded;
  return r;
}

}  // namespace frame::daemon
