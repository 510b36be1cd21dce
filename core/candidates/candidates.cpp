#include "core/candidates/candidates.hpp"

#include <algorithm>

namespace frame {

namespace {

double distance_m(const KeyframeDescriptor& a, const KeyframeDescriptor& b) {
  return (a.T_map_sensor.translation() - b.T_map_sensor.translation()).norm();
}

}  // namespace

std::vector<Candidate> find_candidates(const PlaceIndex& own_index, const std::vector<KeyframeDescriptor>& own,
                                       const std::vector<KeyframeDescriptor>& peer, const CandidateConfig& config) {
  // Every peer q against the own k-d tree: the egocentric query of the paper.
  std::vector<Candidate> all;
  all.reserve(peer.size() * static_cast<size_t>(config.neighbors_per_query));
  for (size_t j = 0; j < peer.size(); ++j)
    for (const Neighbor& n : own_index.knn(peer[j].d.q, config.neighbors_per_query))
      all.push_back({n.index, static_cast<int>(j), n.distance});
  std::sort(all.begin(), all.end(), [](const Candidate& a, const Candidate& b) {
    return a.distance != b.distance ? a.distance < b.distance : (a.own != b.own ? a.own < b.own : a.peer < b.peer);
  });

  // Spread: a pair near an already kept pair in both maps is the same place seen twice,
  // and would only crowd out the other places a tunnel may be confused with.
  std::vector<Candidate> kept;
  for (const Candidate& c : all) {
    if (static_cast<int>(kept.size()) >= config.max_candidates) break;
    const bool duplicate = std::any_of(kept.begin(), kept.end(), [&](const Candidate& k) {
      return distance_m(own[c.own], own[k.own]) < config.min_separation_m &&
             distance_m(peer[c.peer], peer[k.peer]) < config.min_separation_m;
    });
    if (!duplicate) kept.push_back(c);
  }
  return kept;
}

}  // namespace frame
