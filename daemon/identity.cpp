#include "daemon/identity.hpp"

#include <algorithm>

namespace frame::daemon {

const char* to_string(Claim c) {
  switch (c) {
    case Claim::accepted: return "accepted";
    case Claim::own_id: return "own_id";
    case Claim::not_in_swarm: return "not_in_swarm";
    case Claim::impostor: return "impostor";
  }
  return "unknown";
}

IdentityTable::IdentityTable(std::string own_id, IdentityPolicy policy)
    : own_id_(std::move(own_id)), policy_(std::move(policy)) {}

bool IdentityTable::in_swarm(const std::string& robot_id) const {
  return policy_.swarm.empty() ||
         std::find(policy_.swarm.begin(), policy_.swarm.end(), robot_id) != policy_.swarm.end();
}

Claim IdentityTable::claim(const std::string& robot_id, const std::string& participant, double now) {
  if (robot_id == own_id_) return Claim::own_id;
  if (!in_swarm(robot_id)) return Claim::not_in_swarm;
  auto it = holders_.find(robot_id);
  // A transport that could not tell the writer (Cyclone, when it is no longer matched)
  // gives no participant: such a message is heard for a free id but binds nothing.
  if (participant.empty()) return it == holders_.end() ? Claim::accepted : Claim::impostor;
  if (it == holders_.end() || it->second.participant == participant ||
      now - it->second.last_heard > policy_.release_after_s) {
    holders_[robot_id] = Holder{participant, now};
    return Claim::accepted;
  }
  return Claim::impostor;
}

bool IdentityTable::speaks_for(const std::string& robot_id, const std::string& participant) const {
  auto it = holders_.find(robot_id);
  return it != holders_.end() && it->second.participant == participant;
}

void IdentityTable::participant_left(const std::string& participant) {
  for (auto it = holders_.begin(); it != holders_.end();)
    it = it->second.participant == participant ? holders_.erase(it) : std::next(it);
}

std::string IdentityTable::holder(const std::string& robot_id) const {
  auto it = holders_.find(robot_id);
  return it == holders_.end() ? std::string() : it->second.participant;
}

}  // namespace frame::daemon
