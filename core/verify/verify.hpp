// Verification decides: a wrong transform published as a merge is the worst failure.
#pragma once

#include "core/registration/gicp.hpp"

#include <string>
#include <vector>

namespace frame {

struct VerifyConfig {
  int max_refined = 12;             // candidates refined with GICP, at most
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
  // A passing hypothesis that no independent candidate backs is checked where it predicts
  // overlap: on a peer keyframe >= independent_m away whose position it maps next to the
  // own trajectory, fitted from its T12 on the data that its own spheres did not hold.
  // Up to this many such spheres are tried (0 = candidates alone confirm). On balm with a
  // 16-beam peer the right candidate passed in 20 of 20 frames, but no second candidate
  // did: every other one fitted a tunnel stretch (eigenvalue 0.53-0.67).
  int confirmations = 2;
  // A confirmation fitted in a straight stretch fails min_eigenvalue: only its lead holds
  // T12 along the axis there, and it checks the other five directions. It counts only for
  // a strong lead: conditioned and explaining its common volume this well. Measured: right
  // leads with a 16-beam balm peer 6.3-7.5 and 0.99 (their confirmations 0.55-0.57, in
  // corridors); wrong leads that passed: balm <= 2.1, look-alike junctions of the smooth
  // corridor world 5.3-6.7 but at inlier ratios 0.83-0.86.
  double confirm_lead_eigenvalue = 3.0;
  double confirm_lead_inlier_ratio = 0.95;
  // Predicted spheres continue a look-alike as well as the place, so they are tried only
  // where the own map holds no look-alike of the lead's place: no own keyframe more than r
  // away has a q closer than this. Measured (default descriptor): balm's right leads 0.55-1.0;
  // wrong leads of the corridor grid 0.07-0.36, which predicted spheres had confirmed.
  double confirm_min_look_alike_q = 0.45;
  // The peer's path under T12 must keep path_clearance_m clear of own points: a robot does
  // not drive through walls. A crossing is 3-4 samples (0.1 m apart); more than
  // max_path_collisions fails. Measured: right fits 0 (simulated worlds and balm); wrong
  // fits of the corridor grid that pass every sphere check, 3-9 in 60-75 % of them.
  double path_clearance_m = 0.2;
  int max_path_collisions = 2;
};

struct Quality {
  double fitness = 0.0;
  double rmse_m = 0.0;
  double inlier_ratio = 0.0;
  double min_eigenvalue = 0.0;
  double surface_rms_m = 0.0;       // inliers' distance to the own surface (see overlap.hpp)
  size_t path_samples = 0;          // the peer's path under T12 (see free_space.hpp)
  size_t path_collisions = 0;       // of its samples, those that run into own surfaces
};

struct Hypothesis {
  int candidate = -1;               // index into the candidate list (a confirmation: the one it checks)
  bool confirmation = false;        // fitted on a predicted sphere (see confirmations)
  int own_keyframe = -1;            // keyframe ids (confirmation: the nearest own keyframe)
  int peer_keyframe = -1;
  double descriptor_distance = 0.0;
  double yaw_deg = 0.0;
  size_t own_points = 0;            // sphere sizes after downsampling
  size_t peer_points = 0;
  Pose T_own_peer = Pose::Identity();
  Eigen::Vector3d own_position = Eigen::Vector3d::Zero();   // own sphere centre, own map frame
  Eigen::Vector3d peer_position = Eigen::Vector3d::Zero();  // peer sphere centre, peer map frame
  Quality quality;
  bool passes = false;              // thresholds alone
  std::string failed;               // the first threshold it failed
};

Quality quality_of(const GicpResult& r);
// Applies the thresholds to one hypothesis (sets passes / failed).
void check_thresholds(Hypothesis& h, const VerifyConfig& config);
// The same for a confirmation of `lead` (see confirm_lead_eigenvalue).
void check_confirmation(Hypothesis& c, const Hypothesis& lead, const VerifyConfig& config);
// Two T12 agree when they rotate alike and move the peer's data alike: the translation is
// compared where the data is (at `at`, a point of the peer map), not at the peer map's
// origin, which may lie 100 m away and turn a 0.3 deg difference into 0.5 m.
bool agree(const Pose& a, const Pose& b, const Eigen::Vector3d& at, const VerifyConfig& config);

struct Decision {
  int accepted = -1;                // index into `hypotheses`, -1 = no overlap
  int best = -1;                    // the best candidate of the strongest group, accepted or not
  int support = 0;                  // further independent hypotheses that agree with it
  int rivals = 0;                   // independent hypotheses of the strongest disagreeing group
  std::string reason;
};

// Picks the hypothesis to publish, or none. It must pass the thresholds. Passing
// hypotheses are grouped by agreement; a wrong place of a self-similar tunnel gives its own
// transform, while the right places agree on one. When a disagreeing group exists, the
// winner needs more than twice its independent hypotheses, else the answer is no overlap.
Decision decide(const std::vector<Hypothesis>& hypotheses, const VerifyConfig& config);

}  // namespace frame
