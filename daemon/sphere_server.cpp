#include "daemon/sphere_server.hpp"

#include "core/submap/voxel.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/submap_codec.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <map>

namespace frame::daemon {

namespace {
// Spheres kept for identical requests from different requesters (an export while peers
// merge): a few, since each is at most max_points.
constexpr size_t kCacheEntries = 4;
}  // namespace

SphereServerParams reply_params(const MergeConfig& merge) {
  SphereServerParams p;
  p.thin_voxel_m = merge.sphere.voxel_m;
  p.wide_radius_m = merge.sphere.r;
  p.wide_voxel_m = merge.sphere.refine_voxel_m;
  return p;
}

ThinnedSphere thin_reply(Cloud points, double radius, const SphereServerParams& params) {
  ThinnedSphere t;
  t.points = std::move(points);
  t.voxel_m = params.map_voxel_m;
  const double thin = radius > params.wide_radius_m ? std::max(params.thin_voxel_m, params.wide_voxel_m) : params.thin_voxel_m;
  if (thin > t.voxel_m) {
    t.voxel_m = thin;
    t.points = voxel_downsample(t.points, t.voxel_m);
  }
  while (t.points.size() > params.max_points) {
    t.voxel_m *= 1.5;
    t.points = voxel_downsample(t.points, t.voxel_m);
  }
  return t;
}

SphereRequest counted_peer(const RobotMap& peer, const SphereServerParams& params, size_t* bytes) {
  std::map<int, const KeyframeDescriptor*> by_id;
  for (const auto& k : peer.keyframes) by_id[k.keyframe] = &k;
  return [&peer, params, bytes, by_id = std::move(by_id)](int keyframe, double r) -> std::optional<Cloud> {
    const auto it = by_id.find(keyframe);
    if (it == by_id.end()) return std::nullopt;
    const Eigen::Vector3d centre = it->second->T_map_sensor.translation();
    Cloud points = peer.map.sphere(centre, r);
    const ThinnedSphere t = thin_reply(points, r, params);
    *bytes += transport::submap_wire_bytes(t.points, centre, static_cast<float>(r), t.voxel_m, it->second->d.w);
    return points;
  };
}

SphereServer::SphereServer(SphereServerParams params, SphereSource source, Publish publish,
                           std::shared_ptr<spdlog::logger> log)
    : params_(params), source_(std::move(source)), publish_(std::move(publish)), log_(std::move(log)),
      queue_(params.queue) {}

SphereServer::~SphereServer() { stop(); }

void SphereServer::start() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (running_) return;
  running_ = true;
  thread_ = std::thread([this] { run(); });
}

void SphereServer::stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    running_ = false;
    queue_.clear();
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

Enqueue SphereServer::submit(const transport::SubmapRequest& r) {
  Enqueue e;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!running_) return Enqueue::refused;
    e = queue_.push(r);
    if (e == Enqueue::coalesced) ++counters_.coalesced;
    if (e == Enqueue::replaced_oldest) ++counters_.replaced;
  }
  if (e != Enqueue::refused) cv_.notify_one();
  return e;
}

SphereServerCounters SphereServer::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return counters_;
}

void SphereServer::run() {
  while (true) {
    std::optional<transport::SubmapRequest> r;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] { return !running_ || !queue_.empty(); });
      if (!running_) return;
      r = queue_.pop();
    }
    if (!r) continue;
    try {
      serve(*r);
    } catch (const std::exception& e) {
      log_->error("sphere request {} from {}: {}", r->request_id, r->requester, e.what());
    }
  }
}

const SphereServer::Cut& SphereServer::cut(int keyframe, float radius) {
  const size_t map_keyframes = source_.keyframes();
  for (const auto& c : cache_)
    if (c.keyframe == keyframe && c.radius == radius && c.map_keyframes == map_keyframes) return c;
  Cut c;
  c.keyframe = keyframe;
  c.radius = radius;
  c.map_keyframes = map_keyframes;
  if (auto s = source_.cut(keyframe, radius)) {
    c.center = s->first;
    c.points = std::move(s->second);
  }
  ThinnedSphere t = thin_reply(std::move(c.points), radius, params_);
  c.points = std::move(t.points);
  c.voxel_m = t.voxel_m;
  cache_.push_front(std::move(c));
  if (cache_.size() > kCacheEntries) cache_.pop_back();
  return cache_.front();
}

void SphereServer::serve(transport::SubmapRequest r) {
  bool clamped = false;
  if (r.radius > params_.max_radius_m) {
    r.radius = params_.max_radius_m;
    clamped = true;
  }
  const bool known = r.keyframe >= 0 && static_cast<size_t>(r.keyframe) < source_.keyframes();
  // Logged at debug: a requester may ask for as many unknown keyframes as it likes.
  if (!known) log_->debug("sphere request {} from {}: no keyframe {}; answering empty", r.request_id, r.requester, r.keyframe);
  const Cut& sphere = cut(r.keyframe, r.radius);
  transport::SubmapCoding coding;
  coding.voxel_m = sphere.voxel_m;
  auto chunks = transport::encode_submap(sphere.points, sphere.center, r.radius, r, transport::kMaxChunkPoints, coding);
  if (known && source_.w) attach_w(chunks.front(), source_.w(r.keyframe));
  size_t bytes = 0;
  for (const auto& c : chunks) {
    bytes += transport::wire_bytes(c);
    publish_(c);
  }
  log_->debug("served sphere {} to {}: keyframe {}, r {:.1f} m, {} points, {} chunks, {} bytes", r.request_id,
              r.requester, r.keyframe, r.radius, sphere.points.size(), chunks.size(), bytes);
  std::lock_guard<std::mutex> lock(mutex_);
  counters_.bytes_sent += bytes;
  ++counters_.served;
  counters_.radius_clamped += clamped ? 1 : 0;
  counters_.unknown_keyframe += known ? 0 : 1;
}

}  // namespace frame::daemon
