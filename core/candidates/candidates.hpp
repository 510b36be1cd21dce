// Candidate pairs (own keyframe, peer keyframe) from the place index, best first.
// Self-similar tunnels defeat a single nearest neighbour, so K pairs are kept, spread
// over the maps: two candidates closer than `min_separation_m` in both maps are one place.
#pragma once

#include "core/index/place_index.hpp"

#include <vector>

namespace frame {

struct CandidateConfig {
  // Own neighbours looked up for each peer q. As many as the list keeps: a few own
  // keyframes (look-alike places) are the nearest q of most peer queries, and with 3 a
  // query the spreading then dropped them all, leaving 5-6 candidates and none of the
  // right place (balm, bench/bench_retrieval: 3 -> 12 put a right pair among the
  // candidates in 20/20 same-sensor splits, was 19, and 20/20 of balm-far, was 17).
  int neighbors_per_query = 12;
  // Pairs kept after spreading. 8 -> 12: in the simulated opposite-headings pair the right
  // lead's own place has a look-alike (no predicted confirmation), and the independent
  // right candidate that backs it is the 10th. In the prefix sweeps (mine and corridors,
  // 5 seeds) it added 0-3 right merges a seed and no wrong one.
  int max_candidates = 12;
  // Spreading distance in the own and peer maps. Verification's independence distance
  // (VerifyConfig::independent_m): closer pairs cut the same spheres and are no second
  // opinion. From 3 m to 5 m on balm: 17 -> 18 of 20 recovered, merge_total 325 -> 245 ms.
  double min_separation_m = 5.0;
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
