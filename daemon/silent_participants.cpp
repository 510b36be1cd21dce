#include "daemon/silent_participants.hpp"

namespace frame::daemon {

void SilentParticipants::appeared(const std::string& participant, double now) {
  if (participant.empty()) return;
  entries_.emplace(participant, Entry{now, false});
}

void SilentParticipants::heard(const std::string& participant) {
  if (participant.empty()) return;
  entries_.erase(participant);
}

void SilentParticipants::left(const std::string& participant) {
  entries_.erase(participant);
}

std::vector<SilentParticipant> SilentParticipants::due(double now) {
  std::vector<SilentParticipant> out;
  for (auto& [participant, e] : entries_) {
    if (e.reported || now - e.since < report_after_s_) continue;
    e.reported = true;
    out.push_back({participant, now - e.since});
  }
  return out;
}

}  // namespace frame::daemon
