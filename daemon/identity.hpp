// Who may speak for which robot id. Without DDS Security anyone on the domain can put any
// robot_id into a message; what the transport does tell is which participant wrote it
// (transport::Origin). So an id belongs to the first participant heard speaking for it, for
// as long as that participant keeps speaking; a second participant claiming the id is an
// impostor whose messages are dropped and counted. A forged Status or result can then
// neither stop the merges with a peer nor put words in its mouth. (With DDS Security the
// participant itself is authenticated, and the per-robot partitions make this binding the
// certificate's.) Plain data, no threads: the daemon holds one under its mutex.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace frame::daemon {

// The verdict on a message that speaks as `robot_id`.
enum class Claim {
  accepted,      // the id is in the swarm and this participant holds it (or now takes it)
  own_id,        // our own id from another participant: never believed
  not_in_swarm,  // swarm.robots is set and does not list the id
  impostor,      // another participant holds the id
};
const char* to_string(Claim c);

struct IdentityPolicy {
  std::vector<std::string> swarm;  // the allow-list (swarm.robots); empty: any well-formed id
  // A holder silent this long gives the id up, so that a restarted robot's new participant
  // takes it over even when DDS reports the old one gone late (a Fast DDS reader sees a
  // Cyclone participant leave only when its lease expires). The daemon uses its peer
  // timeout: an id is free only once its robot counts as lost, so a flooding impostor
  // cannot take it in a moment's silence of a loaded robot.
  double release_after_s = 10.0;
};

class IdentityTable {
 public:
  IdentityTable(std::string own_id, IdentityPolicy policy);

  // A message from `participant` speaking as `robot_id`, heard at `now` (steady seconds).
  // An accepted claim binds the id to the participant, or refreshes the binding. An empty
  // participant (the transport could not tell) is heard for a free id and binds nothing.
  Claim claim(const std::string& robot_id, const std::string& participant, double now);

  // Whether `participant` holds `robot_id` now (no binding is made): replies and results
  // are believed only from the robot they name.
  bool speaks_for(const std::string& robot_id, const std::string& participant) const;

  // Whether a robot id belongs to the swarm (always true without an allow-list).
  bool in_swarm(const std::string& robot_id) const;

  // The participant left the domain: the ids it held are free.
  void participant_left(const std::string& participant);

  // The participant holding an id, "" when none.
  std::string holder(const std::string& robot_id) const;

 private:
  struct Holder {
    std::string participant;
    double last_heard = 0.0;
  };
  std::string own_id_;
  IdentityPolicy policy_;
  std::map<std::string, Holder> holders_;
};

}  // namespace frame::daemon
