// Remote participants that appeared on the domain and never sent anything FRAME reads. A
// daemon publishes its status every status period, so one that stays silent long after
// DDS reported it is not a working peer: a reader-only tool (frame-net echo), another
// program on the domain, or a peer whose DDS Security handshake never completed (Cyclone
// 0.10 and Fast DDS 2.9.1 can deadlock there: README "Securing a swarm"). The daemon warns
// once for each, so that an operator sees why two robots do not merge. Plain data, no
// threads: the daemon holds one under its mutex.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace frame::daemon {

struct SilentParticipant {
  std::string participant;
  double silent_s = 0.0;  // since it appeared
};

class SilentParticipants {
 public:
  // A participant is reported once it has been silent this long since it appeared.
  explicit SilentParticipants(double report_after_s) : report_after_s_(report_after_s) {}

  // DDS reported the participant at `now` (steady seconds); a repeated report keeps the
  // first time.
  void appeared(const std::string& participant, double now);
  // A message from the participant arrived (whatever became of it): it is not silent. A
  // working daemon speaks every status period, so a message heard before DDS reported the
  // participant is followed by more. An empty participant (the transport could not tell)
  // is ignored.
  void heard(const std::string& participant);
  // The participant left the domain: it is forgotten (a new appearance starts over).
  void left(const std::string& participant);

  // The participants silent for report_after_s at `now` and not reported before, each
  // returned once, by participant.
  std::vector<SilentParticipant> due(double now);

  size_t tracked() const { return entries_.size(); }

 private:
  struct Entry {
    double since = 0.0;
    bool reported = false;
  };
  double report_after_s_;
  std::map<std::string, Entry> entries_;  // appeared and not heard since: one a participant DDS reports
};

}  // namespace frame::daemon
