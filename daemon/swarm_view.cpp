#include "daemon/swarm_view.hpp"

#include "core/submap/voxel.hpp"
#include "transport/descriptor_wire.hpp"
#include "transport/validate.hpp"

#include <unistd.h>

#include <chrono>
#include <set>

namespace frame::daemon {

namespace {
double steady_now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

SwarmView::SwarmView(const transport::TransportConfig& config) : config_(config), t0_(steady_now()) {
  config_.participant_name = "frame-cli";
  config_.subscribe_keyframes = false;
  transport_ = transport::make_transport(config_);
  // A requester id no robot uses: the replies are addressed to it.
  const std::string me = "frame-cli-" + std::to_string(::getpid());
  client_ = std::make_unique<SubmapClient>(me, [this](const transport::SubmapRequest& r) { transport_->publish(r); });
}

SwarmView::~SwarmView() { stop(); }

double SwarmView::now() const { return steady_now() - t0_; }

void SwarmView::start() {
  // What the CLI hears is untrusted too: an invalid message is not stored (transport/validate.hpp).
  transport::Handlers h;
  h.on_status = [this](const transport::Status& s, const transport::Origin&) {
    if (transport::validate(s)) return;
    std::lock_guard<std::mutex> lock(mutex_);
    SwarmRobot& r = robots_[s.robot_id];
    r.status = s;
    r.last_seen = now();
    r.instances[s.instance] = r.last_seen;
  };
  h.on_descriptors = [this](const transport::DescriptorBatch& b, const transport::Origin&) {
    if (transport::validate(b)) return;
    std::lock_guard<std::mutex> lock(mutex_);
    SwarmRobot& r = robots_[b.robot_id];
    if (r.status.robot_id.empty()) r.status.robot_id = b.robot_id, r.status.descriptor_backend = b.backend;
    for (const auto& k : b.keyframes) r.keyframes[k.keyframe] = transport::decode_pose(b, k);
  };
  h.on_merge_result = [this](const transport::MergeResultMsg& m, const transport::Origin&) {
    if (transport::validate(m)) return;
    std::lock_guard<std::mutex> lock(mutex_);
    results_[{m.robot_id, m.peer_id}] = m;
  };
  h.on_submap_chunk = [this](const transport::SubmapChunk& c, const transport::Origin& o) { client_->on_chunk(c, o); };
  transport_->start(h);
}

void SwarmView::stop() {
  if (client_) client_->cancel();
  if (transport_) transport_->stop();
}

std::map<std::string, SwarmRobot> SwarmView::robots() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return robots_;
}

std::vector<transport::MergeResultMsg> SwarmView::results() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<transport::MergeResultMsg> out;
  for (const auto& [k, r] : results_) out.push_back(r);
  return out;
}

std::map<std::string, Pose> SwarmView::frames_from(const std::string& ref) const {
  ResultGraph g;
  std::set<std::string> ids;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [k, r] : results_) {
      g.add(r);
      ids.insert(r.robot_id);
      ids.insert(r.peer_id);
    }
    for (const auto& [id, r] : robots_) ids.insert(id);
  }
  std::map<std::string, Pose> out{{ref, Pose::Identity()}};
  for (const auto& id : ids) {
    if (id == ref) continue;
    // Direct merge by ref first, else any chain of direct merges.
    bool found = false;
    for (const auto& r : results()) {
      if (r.robot_id == ref && r.peer_id == id && r.status == "merged") {
        out[id] = from_pose12(r.T_own_peer);
        found = true;
      }
    }
    if (found) continue;
    if (auto c = g.compose(ref, id, 0.0)) out[id] = from_pose12(c->T_own_peer);
  }
  return out;
}

std::string SwarmView::default_reference() const {
  std::map<std::string, int> count;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, r] : robots_) count[id] += 0;
    for (const auto& [k, r] : results_)
      if (r.status == "merged") ++count[r.robot_id], ++count[r.peer_id];
  }
  std::string best;
  int n = -1;
  for (const auto& [id, c] : count)
    if (c > n) best = id, n = c;
  return best;
}

std::vector<int> cover_keyframes(const std::map<int, Pose>& keyframes, double spacing) {
  std::vector<int> centres;
  std::vector<Eigen::Vector3d> at;
  for (const auto& [k, T] : keyframes) {
    const Eigen::Vector3d p = T.translation();
    bool covered = false;
    for (const auto& c : at)
      if ((c - p).norm() <= spacing) covered = true;
    if (covered) continue;
    centres.push_back(k);
    at.push_back(p);
  }
  return centres;
}

Cloud SwarmView::fetch_map(const std::string& robot, double radius, double voxel_m, double timeout_s,
                           FetchStats* stats) {
  std::map<int, Pose> kfs;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = robots_.find(robot);
    if (it != robots_.end()) kfs = it->second.keyframes;
  }
  VoxelMap map(voxel_m);
  for (int k : cover_keyframes(kfs, radius / 2.0)) {
    SubmapRequestStats st;
    auto pts = client_->request(robot, k, radius, timeout_s, 2, &st);
    if (stats) {
      ++stats->spheres;
      stats->answered += pts ? 1 : 0;
      stats->bytes += st.wire_bytes;
    }
    if (pts) map.insert(*pts);
  }
  return map.points();
}

}  // namespace frame::daemon
