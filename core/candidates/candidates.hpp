// Candidate pairs (own keyframe, peer keyframe) from the place index, best first.
// Self-similar tunnels defeat a single nearest neighbour, so K pairs are kept, spread
// over the maps: two candidates closer than `min_separation_m` in both maps are one place.
#pragma once

#include "core/index/place_index.hpp"

#include <vector>

namespace frame {

struct CandidateConfig {
  int neighbors_per_query = 3;    // own neighbours looked up for each peer q
  int max_candidates = 8;         // pairs kept after spreading
  double min_separation_m = 3.0;  // spreading distance in the own and peer maps
  int yaw_hypotheses = 2;         // yaw peaks of w tried per pair (a tunnel is alike both ways)
};

struct Candidate {
  int own = -1;        // index into own keyframes
  int peer = -1;       // index into peer keyframes
  float distance = 0;  // Euclidean distance between the two q
};

std::vector<Candidate> find_candidates(const PlaceIndex& own_index,
                                       const std::vector<KeyframeDescriptor>& own,
                                       const std::vector<KeyframeDescriptor>& peer,
                                       const CandidateConfig& config);

}  // namespace frame
