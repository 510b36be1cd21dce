// Verification decides: a wrong transform published as a merge is the worst failure.
#pragma once

#include "core/registration/gicp.hpp"

#include <string>
#include <vector>

namespace frame {

struct VerifyConfig {
  int max_refined = 8;              // candidates refined with GICP, at most
  int settle_support = 1;           // stop refining once this many agree and none disagrees
  int min_support = 1;              // independent hypotheses that must agree with the winner:
                                    // a lone fit, however good, is no merge (0 = thresholds alone)
  double max_rmse_m = 0.35;         // GICP RMSE over its correspondences (< max_correspondence_m)
  double min_inlier_ratio = 0.45;   // over the common volume of the two spheres
  double inlier_m = 0.3;            // a peer point with an own point this close is an inlier
  // The inliers' RMS distance to the own surface. A look-alike place fits at inlier_m, but
  // not at the scale of the wall's roughness, which never repeats. Measured: simulated mine
  // right 0.008-0.015 m, look-alikes 0.088-0.111 m; balm right 0.028-0.036 m,
  // its corridor seen backwards (180 deg off) 0.058-0.062 m.
  double max_surface_rms_m = 0.05;
  // Per inlier: a straight tunnel leaves its axis free. Measured: right fits 0.96-2.0 on
  // balm, 1.39-37 in the simulated mine; a synthetic straight corridor 0.56, look-alike
  // junctions of smooth corridors and balm's wrong places 0.60-0.85.
  double min_eigenvalue = 0.9;
  double agree_translation_m = 0.5; // two candidates agree when their T12 differ less
  double agree_rotation_deg = 2.0;
  double independent_m = 5.0;       // two candidates whose keyframes are this far apart, in
                                    // either map, see different spheres: independent evidence
};

struct Quality {
  double fitness = 0.0;
  double rmse_m = 0.0;
  double inlier_ratio = 0.0;
  double min_eigenvalue = 0.0;
  double surface_rms_m = 0.0;       // inliers' distance to the own surface (see overlap.hpp)
};

struct Hypothesis {
  int candidate = -1;               // index into the candidate list
  Pose T_own_peer = Pose::Identity();
  Eigen::Vector3d own_position = Eigen::Vector3d::Zero();   // own keyframe, own map frame
  Eigen::Vector3d peer_position = Eigen::Vector3d::Zero();  // peer keyframe, peer map frame
  Quality quality;
  bool passes = false;              // thresholds alone
  std::string failed;               // the first threshold it failed
};

Quality quality_of(const GicpResult& r);
// Applies the thresholds to one hypothesis (sets passes / failed).
void check_thresholds(Hypothesis& h, const VerifyConfig& config);
// Two T12 agree when they rotate alike and move the peer's data alike: the translation is
// compared where the data is (at `at`, a point of the peer map), not at the peer map's
// origin, which may lie 100 m away and turn a 0.3 deg difference into 0.5 m.
bool agree(const Pose& a, const Pose& b, const Eigen::Vector3d& at, const VerifyConfig& config);

struct Decision {
  int accepted = -1;                // index into `hypotheses`, -1 = no overlap
  int support = 0;                  // further independent hypotheses that agree with it
  int rivals = 0;                   // independent hypotheses of the strongest disagreeing group
  std::string reason;
};

// Picks the hypothesis to publish, or none. It must pass the thresholds. Passing
// hypotheses are grouped by agreement; a wrong place of a self-similar tunnel gives its own
// transform, while the right places agree on one. When a disagreeing group exists, the
// winner needs at least twice its independent hypotheses, else the answer is no overlap.
Decision decide(const std::vector<Hypothesis>& hypotheses, const VerifyConfig& config);

}  // namespace frame
