#include "daemon/peers.hpp"

#include "core/verify/verify.hpp"
#include "transport/descriptor_wire.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <set>
#include <sstream>

namespace frame::daemon {

const char* to_string(PeerState s) {
  switch (s) {
    case PeerState::Active: return "active";
    case PeerState::Incompatible: return "incompatible";
    case PeerState::Collided: return "collided";
    case PeerState::Lost: return "lost";
  }
  return "?";
}

const char* to_string(PeerEventKind k) {
  switch (k) {
    case PeerEventKind::none: return "none";
    case PeerEventKind::discovered: return "discovered";
    case PeerEventKind::restarted: return "restarted";
    case PeerEventKind::back: return "back";
    case PeerEventKind::lost: return "lost";
    case PeerEventKind::own_id_collision: return "own_id_collision";
    case PeerEventKind::id_collision: return "id_collision";
    case PeerEventKind::id_collision_resolved: return "id_collision_resolved";
    case PeerEventKind::incompatible_version: return "incompatible_version";
    case PeerEventKind::incompatible_backend: return "incompatible_backend";
  }
  return "unknown";
}

std::vector<size_t> retrieval_queries(size_t n, size_t max_queries) {
  std::vector<size_t> out;
  if (n <= max_queries) {
    for (size_t i = 0; i < n; ++i) out.push_back(i);
    return out;
  }
  const size_t newest = max_queries / 2, older = n - newest, spread = max_queries - newest;
  for (size_t j = 0; j < spread; ++j) out.push_back(j * older / spread);
  for (size_t i = older; i < n; ++i) out.push_back(i);
  return out;
}

int version_major(const std::string& version) {
  if (version.empty() || !std::isdigit(static_cast<unsigned char>(version[0]))) return -1;
  return std::atoi(version.c_str());
}

PeerTable::PeerTable(std::string own_id, uint64_t own_instance, std::string own_version, std::string own_backend,
                     PeerPolicy policy)
    : own_id_(std::move(own_id)),
      own_version_(std::move(own_version)),
      own_backend_(std::move(own_backend)),
      own_instance_(own_instance),
      policy_(policy) {}

PeerInfo& PeerTable::entry(const std::string& robot_id) {
  PeerInfo& p = peers_[robot_id];
  p.robot_id = robot_id;
  return p;
}

PeerInfo* PeerTable::find(const std::string& robot_id) {
  auto it = peers_.find(robot_id);
  return it == peers_.end() ? nullptr : &it->second;
}
const PeerInfo* PeerTable::find(const std::string& robot_id) const {
  auto it = peers_.find(robot_id);
  return it == peers_.end() ? nullptr : &it->second;
}

// Incompatibility is sticky for the instance: the same process does not change version.
PeerEvent PeerTable::check_compatible(PeerInfo& p) {
  if (p.state == PeerState::Collided || p.state == PeerState::Incompatible) return {};
  std::string why;
  PeerEventKind kind = PeerEventKind::none;
  if (!p.version.empty() && version_major(p.version) != version_major(own_version_)) {
    why = "incompatible version " + p.version + " (own " + own_version_ + ", majors differ)";
    kind = PeerEventKind::incompatible_version;
  } else if (!p.backend.empty() && p.backend != own_backend_) {
    why = "descriptor backend \"" + p.backend + "\" differs from the own \"" + own_backend_ +
          "\" (descriptors are not comparable)";
    kind = PeerEventKind::incompatible_backend;
  }
  if (why.empty()) return {};
  p.state = PeerState::Incompatible;
  p.reason = why;
  p.descriptors.clear();
  return {kind, "peer " + p.robot_id + ": " + why + "; not merging with it"};
}

PeerEvent PeerTable::on_status(const transport::Status& s, double now) {
  if (s.robot_id == own_id_) {
    if (s.instance == own_instance_) return {};
    own_collision_ = true;
    if (own_collision_reported_[s.instance]) return {};
    own_collision_reported_[s.instance] = true;
    std::ostringstream m;
    m << "robot id collision: another framed (instance " << std::hex << s.instance
      << ") also uses the id \"" << own_id_ << "\"; its messages are ignored, fix the configs";
    return {PeerEventKind::own_id_collision, m.str()};
  }
  const bool known = peers_.count(s.robot_id) > 0;
  PeerInfo& p = entry(s.robot_id);
  PeerEvent log;

  auto& seen = instances_[s.robot_id];
  auto last = last_instance_.find(s.robot_id);
  if (last != last_instance_.end() && last->second != s.instance) {
    auto prev = seen.find(s.instance);
    if (prev != seen.end() && now - prev->second < policy_.peer_timeout_s) {
      // A -> B -> A within the timeout: two live processes share the id.
      if (p.state != PeerState::Collided) {
        p.state = PeerState::Collided;
        p.reason = "two processes (instances) use this robot id";
        p.descriptors.clear();
        log = {PeerEventKind::id_collision, "robot id collision: two framed processes use the id \"" +
                                                s.robot_id + "\"; not merging with either until one stops"};
      }
    } else if (p.state != PeerState::Collided) {
      // A new instance and the old one is gone: a restart. Its map frame may be new.
      std::ostringstream m;
      m << "peer " << s.robot_id << " restarted (instance " << std::hex << last->second << " -> " << s.instance
        << "); its descriptors are reset";
      log = {PeerEventKind::restarted, m.str()};
      p.descriptors.clear();
      p.merges = 0;
      p.merged_own_keyframes = p.merged_peer_keyframes = 0;
      p.last_attempt = -1.0;
      p.given_up = 0;
      p.last_given_up = -1.0;
      if (p.state != PeerState::Active) p.state = PeerState::Active, p.reason.clear();
    }
  }
  seen[s.instance] = now;
  last_instance_[s.robot_id] = s.instance;
  // A collided id stays collided while both instances live; when only one is heard for the
  // whole timeout, it is one robot again.
  if (p.state == PeerState::Collided) {
    bool others_alive = false;
    for (const auto& [inst, t] : seen)
      if (inst != s.instance && now - t < policy_.peer_timeout_s) others_alive = true;
    if (!others_alive) {
      p.state = PeerState::Active;
      p.reason.clear();
      log = {PeerEventKind::id_collision_resolved,
             "robot id \"" + s.robot_id + "\" is used by one process again; merging resumes"};
    }
  }

  p.version = s.version;
  if (!s.descriptor_backend.empty()) p.backend = s.descriptor_backend;
  p.instance = s.instance;
  p.map_points = s.map_points;
  p.status_keyframes = s.keyframes;
  if (p.state == PeerState::Lost) {
    p.state = PeerState::Active;
    p.reason.clear();
    if (!log) log = {PeerEventKind::back, "peer " + s.robot_id + " is back"};
  }
  p.last_seen = now;
  if (p.first_seen < 0) p.first_seen = now;
  if (PeerEvent incompatible = check_compatible(p)) return incompatible;
  if (!known && !log)
    log = {PeerEventKind::discovered, "discovered peer " + s.robot_id + " (version " + s.version + ", " + p.backend + ")"};
  return log;
}

PeerEvent PeerTable::on_descriptors(const transport::DescriptorBatch& b, size_t wire_bytes, double now) {
  if (b.robot_id == own_id_) return {};  // another process with our id: reported by on_status
  const bool known = peers_.count(b.robot_id) > 0;
  PeerInfo& p = entry(b.robot_id);
  p.last_seen = now;
  if (p.first_seen < 0) p.first_seen = now;
  if (p.state == PeerState::Lost) p.state = PeerState::Active, p.reason.clear();
  if (!b.backend.empty()) p.backend = b.backend;
  if (PeerEvent incompatible = check_compatible(p)) return incompatible;
  if (p.state != PeerState::Active) return {};
  for (const auto& k : b.keyframes) {
    p.descriptors[k.keyframe] = transport::decode_keyframe(b, k);  // w comes with a sphere
  }
  p.descriptor_bytes += wire_bytes;
  if (!known) return {PeerEventKind::discovered, "discovered peer " + b.robot_id + " from its descriptors (" + p.backend + ")"};
  return {};
}

std::vector<PeerEvent> PeerTable::check_liveness(double now) {
  std::vector<PeerEvent> logs;
  for (auto& [id, p] : peers_) {
    if (p.state != PeerState::Active || p.last_seen < 0) continue;
    if (now - p.last_seen > policy_.peer_timeout_s) {
      p.state = PeerState::Lost;
      std::ostringstream m;
      m << "peer " << id << " lost: nothing heard for " << static_cast<int>(now - p.last_seen)
        << " s; merges with it wait until it is back";
      p.reason = "silent";
      logs.push_back({PeerEventKind::lost, m.str()});
    }
  }
  return logs;
}

std::vector<std::string> PeerTable::due_merges(size_t own_keyframes, double now) {
  std::vector<std::pair<double, std::string>> due;
  if (own_keyframes < static_cast<size_t>(policy_.min_keyframes)) return {};
  const double g = 1.0 + policy_.remerge_growth;
  for (auto& [id, p] : peers_) {
    if (p.state != PeerState::Active || p.in_flight) continue;
    const size_t n = p.descriptors.size();
    if (n < static_cast<size_t>(policy_.min_keyframes)) continue;
    std::string why;
    if (p.merges == 0 && p.last_attempt < 0) why = "discovery";
    else if (static_cast<double>(own_keyframes) >= g * static_cast<double>(p.merged_own_keyframes) ||
             static_cast<double>(n) >= g * static_cast<double>(p.merged_peer_keyframes))
      why = "growth";
    else if (p.last_attempt_unanswered && now - p.last_attempt >= policy_.retry_unanswered_s)
      why = "retry";
    else if (!p.has_merged && now - p.last_attempt >= policy_.refresh_s &&
             (own_keyframes > p.merged_own_keyframes || n > p.merged_peer_keyframes))
      why = "refresh";
    if (why.empty()) continue;
    if (p.trigger.empty()) {
      p.trigger = why;
      p.trigger_time = now;
    }
    // An attempt given up goes behind those waiting since before it.
    due.emplace_back(std::max(p.last_attempt, p.last_given_up), id);
  }
  std::sort(due.begin(), due.end());
  // First merges first: while a peer without a merged result is merging or due, a merged
  // peer's remerge waits (its trigger stands, so its latency counts the wait).
  const bool first_merge_pending = std::any_of(peers_.begin(), peers_.end(), [&](const auto& e) {
    const PeerInfo& p = e.second;
    return p.state == PeerState::Active && !p.has_merged && (p.in_flight || !p.trigger.empty());
  });
  std::vector<std::string> out;
  for (auto& d : due)
    if (!(first_merge_pending && peers_.at(d.second).has_merged)) out.push_back(d.second);
  return out;
}

void PeerTable::attempt_started(const std::string& robot_id, double now) {
  PeerInfo* p = find(robot_id);
  if (!p) return;
  p->attempt_started = now;
  p->attempt_distance = p->retrieval_distance;
}

void PeerTable::attempt_finished(const std::string& robot_id, size_t own_keyframes, size_t peer_keyframes,
                                 bool unanswered, double now) {
  PeerInfo* p = find(robot_id);
  if (!p) return;
  p->in_flight = false;
  p->attempt_started = -1.0;
  ++p->merges;
  p->merged_own_keyframes = own_keyframes;
  p->merged_peer_keyframes = peer_keyframes;
  p->last_attempt = now;
  p->last_attempt_unanswered = unanswered;
  p->given_up = 0;
  p->trigger.clear();
  p->trigger_time = -1.0;
}

namespace {
// Unscored (-1) ranks after every scored distance.
float rank_distance(const PeerInfo& p) {
  return p.retrieval_distance < 0 ? std::numeric_limits<float>::infinity() : p.retrieval_distance;
}
}  // namespace

std::string PeerTable::next_merge(const std::vector<std::string>& queued) const {
  const std::string* best = nullptr;
  const PeerInfo* best_p = nullptr;
  for (const auto& id : queued) {
    const PeerInfo* p = find(id);
    if (!p) continue;
    if (!best_p) { best = &id, best_p = p; continue; }
    const bool first = !p->has_merged, best_first = !best_p->has_merged;
    if (first != best_first) {
      if (first) best = &id, best_p = p;
      continue;
    }
    if (first && rank_distance(*p) < rank_distance(*best_p)) best = &id, best_p = p;
  }
  return best ? *best : std::string();
}

bool PeerTable::should_give_up(const std::string& robot_id, double now) const {
  const PeerInfo* p = find(robot_id);
  if (!p || !p->in_flight || p->attempt_started < 0 || p->has_merged) return false;
  if (p->given_up >= policy_.max_give_ups) return false;
  const double budget = policy_.give_up_after_s * std::ldexp(1.0, p->given_up);
  if (now - p->attempt_started < budget) return false;
  // The running attempt's own chance is that of the maps it started with, not of today's.
  const float mine = p->attempt_distance < 0 ? std::numeric_limits<float>::infinity() : p->attempt_distance;
  const auto clearly_better = [&](float d) {
    return d >= 0 && d <= policy_.give_up_distance_ratio * mine && mine - d >= policy_.give_up_distance_margin;
  };
  if (clearly_better(p->retrieval_distance)) return true;
  return std::any_of(peers_.begin(), peers_.end(), [&](const auto& e) {
    const PeerInfo& o = e.second;
    return e.first != robot_id && o.state == PeerState::Active && !o.has_merged && o.in_flight &&
           o.attempt_started < 0 && clearly_better(o.retrieval_distance);
  });
}

void PeerTable::attempt_given_up(const std::string& robot_id, double now) {
  PeerInfo* p = find(robot_id);
  if (!p) return;
  p->in_flight = false;
  p->attempt_started = -1.0;
  ++p->given_up;
  p->last_given_up = now;
}

std::vector<KeyframeDescriptor> PeerTable::descriptors_of(const std::string& robot_id) const {
  std::vector<KeyframeDescriptor> out;
  if (const PeerInfo* p = find(robot_id))
    for (const auto& [k, d] : p->descriptors) out.push_back(d);
  return out;
}

// ---- results ----------------------------------------------------------------------

double result_score(const transport::MergeResultMsg& r, double max_rmse_m) {
  double base = 0.0;
  if (r.status == "merged") base = 2.0;
  else if (r.status == "composed") base = 1.0;
  else return 0.0;
  const double q = fit_score(r.inlier_ratio, r.rmse_m, max_rmse_m);  // core/verify's one ranking rule
  return base + std::clamp(q, -0.99, 0.99) * 0.5;
}

bool better_result(const transport::MergeResultMsg& candidate, const transport::MergeResultMsg* current,
                   double max_rmse_m) {
  if (!current) return true;
  // A no_overlap answer never replaces anything but another no_overlap (refreshes its stamp).
  if (candidate.status == "no_overlap") return current->status == "no_overlap";
  return result_score(candidate, max_rmse_m) > result_score(*current, max_rmse_m);
}

void ResultGraph::add(const transport::MergeResultMsg& r) { edges_[{r.robot_id, r.peer_id}] = r; }

std::vector<std::string> ResultGraph::robots() const {
  std::set<std::string> s;
  for (const auto& [k, r] : edges_) s.insert(k.first), s.insert(k.second);
  return {s.begin(), s.end()};
}

std::optional<transport::MergeResultMsg> ResultGraph::compose(const std::string& own, const std::string& target,
                                                               double now_stamp) const {
  // Undirected adjacency over direct merges only (composing composed results could loop
  // stale transforms around the swarm).
  struct Step {
    std::string to;
    Pose T_from_to;
    const transport::MergeResultMsg* r;
  };
  std::map<std::string, std::vector<Step>> adj;
  for (const auto& [k, r] : edges_) {
    if (r.status != "merged" || r.robot_id == r.peer_id) continue;
    const Pose T = from_pose12(r.T_own_peer);  // robot <- peer
    adj[r.robot_id].push_back({r.peer_id, T, &r});
    adj[r.peer_id].push_back({r.robot_id, T.inverse(), &r});
  }
  std::map<std::string, std::pair<std::string, const Step*>> parent;
  std::deque<std::string> queue{own};
  parent[own] = {"", nullptr};
  while (!queue.empty() && !parent.count(target)) {
    const std::string at = queue.front();
    queue.pop_front();
    for (const Step& s : adj[at]) {
      if (parent.count(s.to)) continue;
      parent[s.to] = {at, &s};
      queue.push_back(s.to);
    }
  }
  if (!parent.count(target) || target == own) return std::nullopt;
  // Walk back target -> own, composing on the left.
  Pose T = Pose::Identity();
  std::vector<std::string> via;
  transport::MergeResultMsg out;
  out.robot_id = own;
  out.peer_id = target;
  out.status = "composed";
  out.inlier_ratio = 1.0;
  out.min_eigenvalue = 1e30;
  for (std::string at = target; at != own;) {
    const auto& [from, step] = parent.at(at);
    T = step->T_from_to * T;
    // The chain is as good as its weakest link.
    out.fitness = std::max(out.fitness, step->r->fitness);
    out.rmse_m = std::max(out.rmse_m, step->r->rmse_m);
    out.inlier_ratio = std::min(out.inlier_ratio, step->r->inlier_ratio);
    out.min_eigenvalue = std::min(out.min_eigenvalue, step->r->min_eigenvalue);
    if (from != own) via.insert(via.begin(), from);
    at = from;
  }
  if (via.empty()) {
    // One edge: own's own result is not composed again; the peer's result about us is
    // adopted inverted (via = the peer), so that one good direct merge serves both robots.
    const auto& [from, step] = parent.at(target);
    if (step->r->robot_id == own) return std::nullopt;
    via.push_back(target);
  }
  for (size_t i = 0; i < via.size(); ++i) out.via += (i ? "," : "") + via[i];
  out.T_own_peer = to_pose12(T);
  out.stamp = now_stamp;
  return out;
}

transport::Pose12 to_pose12(const Pose& T) {
  transport::Pose12 p{};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p[r * 4 + c] = T.linear()(r, c);
    p[r * 4 + 3] = T.translation()(r);
  }
  return p;
}

Pose from_pose12(const transport::Pose12& p) {
  Pose T = Pose::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = p[r * 4 + c];
    T.translation()(r) = p[r * 4 + 3];
  }
  return T;
}

}  // namespace frame::daemon
