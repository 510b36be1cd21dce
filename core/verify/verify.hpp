// Verification decides: a wrong transform published as a merge is the worst failure.
// This is the one owner of the accept/refuse decision. The merge loop (core/pipeline/)
// fetches, cuts and fits; here every fit is judged (a Verdict: every check, its value, its
// limit, pass or fail, waived or not and why) and the fits together are decided on (a
// Decision: the supporting hypotheses, the rules that accepted or refused, their margins).
// Statuses are enums; to_string() is for the JSON seam and the logs only.
#pragma once

#include "core/registration/gicp.hpp"
#include "core/verify/context.hpp"

#include <array>
#include <string>
#include <vector>

namespace frame {

struct VerifyConfig {
  int max_refined = 12;             // candidates refined with GICP, at most
  int settle_support = 1;           // stop refining once this many agree and none disagrees
  int min_support = 1;              // independent hypotheses that must agree with the winner:
                                    // a lone fit, however good, is no merge (0 = thresholds alone)
  double max_rmse_m = 0.35;         // GICP RMSE over its correspondences (< max_correspondence_m)
  double min_inlier_ratio = 0.45;   // Quality::common_inlier_ratio, over the common volume
  double inlier_m = 0.3;            // a peer point with an own point this close is an inlier
  // The inliers' RMS distance to the own surface. A look-alike place fits at inlier_m, but
  // not at the scale of the wall's roughness, which never repeats. Measured: simulated mine
  // right 0.008-0.015 m, look-alikes 0.088-0.111 m; balm right 0.028-0.036 m,
  // its corridor seen backwards (180 deg off) 0.058-0.062 m.
  double max_surface_rms_m = 0.05;
  // ... or this many times the thicker of the two surfaces there (Quality::surface_noise_m,
  // Quality::peer_noise_m), when that is more: a right fit lies as far from a thick
  // (drift-blurred) surface as the surface is thick, and the other is taken as thick again
  // (sqrt 2). Both maps drift, and the peer's is often the thicker where it drove further:
  // measured on the simulator's 0.5 % drift, right fits 0.059-0.082 m from own surfaces
  // 0.030-0.043 m thick had peer surfaces 0.043-0.055 m thick; wrong places lay 0.087-0.14 m
  // from surfaces at most 0.052 m thick, either side.
  double surface_noise_factor = 1.6;
  // ... and a fit over that limit is still no wrong place when its misfit is the surfaces'
  // blur, not an offset between them (Waiver::blurred_surface): the surface patches' mean
  // offsets (Quality::surface_bend_m) are at most blurred_surface_bend_share of its surface
  // RMS, and that RMS is at most blurred_surface_max_factor times the limit. Two surfaces
  // that coincide, each blurred by drift, leave each patch's inliers spread about the wall
  // with a mean near zero (a patch's ~16 inliers put the mean at a quarter of the spread);
  // a wrong place offsets whole patches. Measured on the scoreboard (20 cases a group,
  // seeds 20261215, 7, 99), fits that failed the surface check alone: right ones (all in
  // the drift groups) 0.22-0.40 of the RMS, at 0.99-2.5 times the limit; wrong places of
  // every group (balm's flips, turns and slides, the drift worlds' look-alikes) 0.40-0.98.
  // Wrong fits that also failed the path check reached 0.34, at 1.48-1.91 times the limit:
  // the cap keeps them out should the path check ever forgive them. 0 = off.
  double blurred_surface_bend_share = 0.35;
  double blurred_surface_max_factor = 1.5;
  // Per inlier: a straight tunnel leaves its axis free. Measured: right fits 0.96-2.0 on
  // balm, 1.39-37 in the simulated mine; a synthetic straight corridor 0.56, look-alike
  // junctions of smooth corridors and balm's wrong places 0.60-0.85.
  double min_eigenvalue = 0.9;
  double agree_translation_m = 0.5; // two candidates agree when their T12 differ less
  double agree_rotation_deg = 2.0;
  // Maps drift: two right local fits D m apart (peer map) differ by the bend between their
  // sites, which grows with D. Two hypotheses agree within the bounds above plus this much
  // a metre of D, capped (agree_bent()); the caps stay well inside what tells a wrong
  // place: a slide along a tunnel (3-8 m on balm at 16 beams) or a turn of a look-alike
  // junction (90 deg). The translation widens: a rotation within agree_rotation_deg moves
  // data D m away by up to D times it. Measured on the simulator's drift (0.5 % and 1 %),
  // right local fits (within 0.25 m / 0.6 deg of the local truth) 20-50 m apart differed
  // by 0.65-0.91 m at the farther site, at most 1.7 deg. The rotation does not widen
  // (bend_deg_per_m 0): the fits that only a wider rotation bound joined to a lead were
  // themselves 2.8-3.0 deg off their local truth, not a bend but poor fits.
  double bend_m_per_m = 0.02;
  double bend_deg_per_m = 0.0;
  double max_bend_m = 0.5;
  double max_bend_deg = 2.0;
  double independent_m = 5.0;       // two candidates whose keyframes are this far apart, in
                                    // either map, see different spheres: independent evidence
  // ... but where the own map repeats the lead's place (Independence::peer_map), only peer
  // sites this far apart count: peer spheres (r 10 m) 5 m apart share 64 % of their volume,
  // 10 m apart 31 %. Measured on the self-similar corridors (seed 20261215): a 180 deg flip
  // (case 82507, 26 m and 90 m off) was carried by peer keyframes 8 m apart; the right
  // merges' support came from peer keyframes 25 m apart (case 82500).
  double look_alike_independent_m = 10.0;
  // Whether Independence::peer_map is used at all. Off by default: on seed 20261215 it
  // removed the corridor grid's and the self-similar corridors' four wrong merges, but the
  // simulated mine's right merges rest on the same pattern (peer keyframe 7 on own 69 and
  // 76, look-alike q 0.34-0.38): of run 62500's 114 prefix pairs, 99 -> 90 right.
  bool look_alike_independence = false;
  // A passing hypothesis that no independent candidate backs is checked where it predicts
  // overlap: on a peer keyframe >= independent_m away whose position it maps next to the
  // own trajectory, fitted from its T12 on the data that its own spheres did not hold.
  // Up to this many such spheres are tried (0 = candidates alone confirm). On balm with a
  // 16-beam peer the right candidate passed in 20 of 20 frames, but no second candidate
  // did: every other one fitted a tunnel stretch (eigenvalue 0.53-0.67).
  int confirmations = 2;
  // A confirmation fitted in a straight stretch fails min_eigenvalue: only its lead holds
  // T12 along the axis there, and it checks the other five directions. The check is waived
  // (Waiver::strong_lead) only for a strong lead: conditioned and explaining its common
  // volume this well. Measured: right leads with a 16-beam balm peer 6.3-7.5 and 0.99
  // (their confirmations 0.55-0.57, in corridors); wrong leads that passed: balm <= 2.1,
  // look-alike junctions of the smooth corridor world 5.3-6.7 but at inlier ratios 0.83-0.86.
  // The inlier ratio is read from the sparser side (confirm_lead_sparse_side): there right
  // leads of balm with a 16-beam own map read 0.92-0.99, so the limit sits between those
  // and the look-alike junctions.
  double confirm_lead_eigenvalue = 3.0;
  double confirm_lead_inlier_ratio = 0.90;
  // ... and explaining it tightly: its fit_score (inliers less the RMSE share) at least this.
  // In a lattice (the corridor grid: one profile everywhere) a tunnel confirmation continues
  // any look-alike of the lead's junction, so it is evidence only for a lead that fits its own
  // sphere as only the place does. Measured (leads of waived confirmations, two seeds):
  // wrong leads of the grid 0.55-0.64 (inlier ratios 0.95-0.96, RMSE 0.22-0.29 m); right
  // leads 0.68 (balm, 16-beam peer), 0.73 (mine), 0.77-0.85 (grid, corridors).
  double confirm_lead_fit_score = 0.66;
  // How the strong-lead rule reads its lead against a tunnel confirmation
  // (strong_lead_rule(lead, confirmation)). axis: the eigenvalue limit on the lead's
  // information along the axis the confirmation leaves free (axis_information()), not on its
  // weakest direction anywhere: the confirmation holds the other directions, and a lead
  // slid along the same tunnel is weak along that same axis. sparse_side: inlier ratio and
  // fit score from the side with fewer points in the common volume (sparse_side()), so that
  // a sparse own map is judged as a sparse peer is. Measured on balm (seeds 20261215, 7):
  // right leads with a 16-beam own map read 0.92-0.99 from the own side at 0.11-0.19 m
  // (0.72-0.84 from the peer side at 0.25-0.34 m); wrong leads 6-18 m off read 0.96-0.99
  // from the own side too, at min_eigenvalue 0.9-2.4 (the one with a tunnel confirmation:
  // 1.59 along its axis), so the eigenvalue limit is what refuses them. A right
  // 16-beam-peer lead conditioned 1.73 held its confirmation's axis at 15.1.
  bool confirm_lead_axis = true;
  bool confirm_lead_sparse_side = true;
  // A confirmation's RMSE and inlier ratio read from the sparser side too (sparse_side(),
  // judge_confirmation()), where it holds all six directions itself: its spheres are
  // concentric, and a 16-beam own map leaves the 64-beam peer's points between its rings
  // with no own point within inlier_m though the fit is right (balm own16: right
  // confirmations 0.06-0.11 m from the truth read 0.40-0.53 inliers at 0.34-0.38 m from the
  // peer side, 0.92-1.00 at 0.11-0.17 m from the own side). Not for a tunnel confirmation
  // (min_eigenvalue waived): where the own map only covers less of the sphere (the corridor
  // grid's 20-keyframe maps, one sensor), its few points fit a wrong place as well, and a
  // tunnel confirmation read that way confirmed a 180 deg flip 2.5 m off (seed 20261215,
  // case 72501: 329 own points against 1431 peer points, 1.00 at 0.10 m).
  bool confirm_sparse_side = true;
  // Its surface check read from the own side too (the own points against the peer's
  // planes: confirmation_reads_own_surface()), where that side explains at least this much
  // and the fit is no slide (min_eigenvalue above kSlideEigenvalue). A 16-beam own map's
  // planes, fitted across its rings, put right 64-beam peer points 0.054-0.070 m off them
  // (balm own16, seeds 20261215 and 7), over the limit; their own points lie 0.023-0.060 m
  // from the peer's planes. From the own side the surface separates no slide: confirmations
  // slid 2.4-6.5 m along the tunnel read 0.042-0.052 m, under their limits, and one
  // confirmed a lead 6.5 m off. What they do not reach is the own side's inlier ratio (right
  // 0.92-1.00, slid 0.70-0.82: the strong lead's limit, confirm_lead_inlier_ratio) or an
  // eigenvalue above a slide's (a slid one at 0.93 inliers held 1.72).
  double confirm_sparse_surface_inlier_ratio = 0.9;
  // The look-alike gate (look_alike_gate()): predicted spheres continue a look-alike as well
  // as the place, so they are tried only where the own map holds no look-alike of the
  // lead's place: no own keyframe more than r away has a q closer than this. Measured
  // (default descriptor): balm's right leads 0.55-1.0; wrong leads of the corridor grid
  // 0.07-0.36, which predicted spheres had confirmed.
  double confirm_min_look_alike_q = 0.45;
  // The peer's map can show a lattice that the own map cannot: a 20-keyframe own map holds
  // one junction of the corridor grid, with no look-alike to be found in it, while the
  // peer's longer map holds several (every peer keyframe's q is received). The look-alike
  // gate in the peer's map (Hypothesis::peer_look_alike): a peer keyframe more than r from
  // the lead's peer keyframe with a q closer than confirm_min_look_alike_q.
  // peer_look_alike: a place that repeats in either map is not confirmed on predicted
  // spheres and refutes no rival on its wider surroundings. Off by default: balm's tunnel
  // repeats in the peer's map at most right places, and its right merges rest on predicted
  // confirmations and the context rule (figures in docs/results.md).
  bool peer_look_alike = false;
  // peer_look_alike_independence: where the lead's place repeats in both maps (or in the
  // peer's, when the own map is too small to hold any keyframe more than r away), agreeing
  // fits count as independent only from peer sites look_alike_independent_m apart
  // (Independence::peer_map): a stretch of a self-similar corridor that fits one look-alike
  // fits the next stretch of it as well.
  bool peer_look_alike_independence = false;
  // peer_look_alike_silent_own: the peer's gate stands in for the own one (no predicted
  // confirmation, no context refutation) only where the own map is too small to hold any
  // keyframe more than r from the lead's own keyframe (its gate reads infinity): the
  // corridor grid's 34 m shift of a 20-keyframe own map was confirmed on a predicted sphere
  // that continues the lattice. Balm's own maps always hold such keyframes.
  bool peer_look_alike_silent_own = false;
  // The peer's path under T12 must keep path_clearance_m clear of own points: a robot does
  // not drive through walls. A crossing is 3-4 samples (0.1 m apart); more than
  // max_path_collisions fails. Measured: right fits 0 (simulated worlds and balm); wrong
  // fits of the corridor grid that pass every sphere check, 3-9 in 60-75 % of them.
  double path_clearance_m = 0.2;
  int max_path_collisions = 2;
  // Drifted maps bend (bend_m_per_m, max_bend_m): a collision D m from the fit's peer site
  // is a graze, not counted, when the path within path_graze_window_m of it, moved across
  // itself as one piece by at most bend_m_per_m x D (capped at max_bend_m), keeps clear
  // (core/verify/free_space.hpp, PathBend). A drifted path lies on walls far away; a wrong
  // place sends it through them, and a crossing cannot be moved off. The window is more
  // than max_bend_m, so that sliding a crossing along the path does not clear it either.
  // On by default. It forgives some wrong fits too, and a forgiven wrong fit can become a
  // rival that refuses the right one. Measured (scoreboard, 20 cases a group, seeds 20261215
  // / 7 / 99), on against off: drift 0.5 % 17 / 19 / 14 against 17 / 19 / 12 right, drift 1 %
  // 13 / 11 / 14 against 13 / 7 / 11, and the wrong drift merge of seed 99 (30906) right;
  // balm (the four groups) equal but for peer16 seed 20261215, 19 against 20 (seam 91: a
  // forgiven flip a rival, ambiguous); the mine, grid and corridor sweeps equal; no wrong
  // merge added. Off: one rigid transform for the whole path.
  bool path_grazes = true;
  double path_graze_window_m = 1.0;
  // The context rule (Rule::context, kContextMinEigenvalue): when disagreeing transforms
  // pass, the lead of each is fitted again on the refinement's wider spheres
  // (SphereConfig::refine_r, at refine_voxel_m), and a rival that its surroundings refute is
  // no rival. Off: the rival rule counts every passing group, and no wide sphere is asked for.
  // On: on the scoreboard's balm groups it turns slides, flips and turns of the tunnel from
  // rivals into refuted fits, and it refutes nothing on the simulator's lattices whose
  // surroundings explain a look-alike as well as the place (explains_worse()); the figures
  // are in docs/results.md.
  bool context = true;
  // Wide conditioning (Waiver::wide_conditioned): a candidate's fit that fails min_eigenvalue
  // alone, at a place with no look-alike in the own map, is carried to the context fit's wider
  // spheres; where they condition it, it takes the wide fit's T12, its 10 m checks measured
  // there, and min_eigenvalue is waived when a wide fit from that T12 holds it and is
  // conditioned (context_status()). A 10 m sphere in a straight stretch leaves the tunnel axis
  // free; the 25 m one holds the bends that fix it. Measured on balm's 16-beam and far groups
  // (seeds 20261215, 7): right-place fits 0.3-1.6 m along the axis read 19.2-20.7 on the wide
  // spheres, the tunnel's other stretches and flips carried there 0.69-4.67. Such a lead is
  // read on its wide spheres by the strong-lead rule, and such a fit is independent support
  // only as its group's lead (decide()): on the corridor grid a stretch beside a junction's
  // look-alike read 41.4, conditioned by that junction. Nor does it contest a lead its own
  // sphere conditions better than a slide (decide()).
  bool wide_conditioning = true;
  // The wide offset search: a candidate's fit that fails min_eigenvalue, alone or with the
  // path check (a fit slid metres along a tunnel puts the peer's path through the walls
  // where the tunnel bends), at a place with no look-alike in the own map nor in the peer's
  // (Hypothesis::peer_look_alike: the search picks a place among the surroundings, and on the
  // corridor grid a short own map shows none of the lattice that the peer's map repeats),
  // is searched again on the context spheres (the candidates' offset search from its T12)
  // and carried there as wide conditioning carries a fit. Tried where wide conditioning
  // did not pass.
  bool wide_search = true;
};

// The rival rule: when two disagreeing transforms both pass, the winner needs more than
// this many times the independent hypotheses of the strongest rival (unit: independent
// hypotheses per rival's). Two places disagreeing is exactly the self-similar tunnel; 2 vs 1
// published a 90 deg turn of the corridor grid, whose junctions are alike every way.
inline constexpr int kRivalEvidenceFactor = 2;

// The dominance rule: a disagreeing group whose best-conditioned candidate (its strongest
// min_eigenvalue, per inlier) is a slide and under 1/kRivalDominanceFactor of the
// best-conditioned group's is no rival, and no lead either (its evidence counts 0). A fit
// slid along a tunnel passes min_eigenvalue barely, while the right fit of the same place
// holds all six directions: on balm at 16 beams the slid fits (6-8 m along the axis) had 1.0-1.5 where
// the right ones had 5-14. Only such a slide is discounted: a group whose best is at most
// kSlideEigenvalue (min_eigenvalue 0.9 passed by about one unit). Junctions of the
// corridor grid, alike every way, are wrong places conditioned 4-95: discounting the
// weaker of two such junctions would let the other publish a flip. Confirmation-only groups are
// never discounted: a confirmation that disagrees with its lead is evidence against it.
inline constexpr double kRivalDominanceFactor = 4.0;
inline constexpr double kSlideEigenvalue = 2.0;

// What one fit measured. Each ratio has one meaning.
struct Quality {
  double fitness = 0.0;             // GICP: mean squared distance over its correspondences (m^2)
  double rmse_m = 0.0;              // GICP: RMS distance over its correspondences (m)
  double gicp_inlier_ratio = 0.0;   // GICP: source points with a correspondence / all source points
  double common_inlier_ratio = 0.0; // peer points within inlier_m of an own point / peer points
                                    // inside the own sphere (core/verify/overlap.hpp)
  double min_eigenvalue = 0.0;      // GICP Hessian's smallest eigenvalue per inlier
  double surface_rms_m = 0.0;       // inliers' distance to the own surface (see overlap.hpp)
  double surface_noise_m = 0.0;     // the own surface's thickness there (see overlap.hpp)
  double peer_noise_m = 0.0;        // the peer surface's thickness there (see overlap.hpp)
  double surface_bend_m = 0.0;      // the patches' offsets: the bend within the sphere (overlap.hpp)
  size_t surface_points = 0;        // the inliers surface_rms_m was measured over
  size_t surface_bend_points = 0;   // ... and those surface_bend_m was (the patches' inliers)
  // GICP Hessian's translation block per inlier, peer map frame (the source's: the
  // perturbation is on the right); min_eigenvalue is its smallest eigenvalue. Zero: not
  // measured. A confirmation's weakest direction is read against its lead's (axis_information()).
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
  // The common volume counted from both sides (core/verify/overlap.hpp): peer points in the
  // own sphere, own points in the peer sphere (0: not measured), and the figures from the
  // own side (ReverseOverlap): a sparse own map is judged from its own points (sparse_side()).
  size_t common_points = 0;
  size_t reverse_common_points = 0;
  double reverse_inlier_ratio = 0.0;
  double reverse_rmse_m = 0.0;
  // The surface check from the own side: the own points' RMS distance to the peer's surface
  // (OverlapChecker with the roles swapped), over reverse_surface_points of them (0: not
  // measured). A 16-beam own map's planes, fitted across its rings, are tilted and rough;
  // the 64-beam peer's are not.
  double reverse_surface_rms_m = 0.0;
  size_t reverse_surface_points = 0;
  size_t path_samples = 0;          // the peer's path under T12 (see free_space.hpp)
  size_t path_collisions = 0;       // of its samples, those that run into own surfaces
  size_t path_grazes = 0;           // collisions forgiven as the drift's (VerifyConfig::path_grazes)
};

// The checks of one fit, in the order they are reported.
enum class Check { rmse, common_inlier_ratio, surface_rms, path_collisions, min_eigenvalue };
inline constexpr size_t kCheckCount = 5;
enum class Bound { at_most, at_least };  // value <= limit, value >= limit
enum class Waiver {
  none,
  // min_eigenvalue of a confirmation whose lead is strong (VerifyConfig::confirm_lead_*):
  // a predicted sphere in a straight stretch checks the five directions its lead does not need.
  strong_lead,
  // min_eigenvalue of a candidate's fit whose context fit passes its context check
  // (VerifyConfig::wide_conditioning): the wider surroundings hold the axis the sphere leaves free.
  wide_conditioned,
  // surface_rms of a fit whose misfit is the two surfaces' blur, not an offset between them
  // (VerifyConfig::blurred_surface_bend_share).
  blurred_surface,
};

struct CheckResult {
  Check check = Check::rmse;
  double value = 0.0;
  double limit = 0.0;
  Bound bound = Bound::at_most;
  bool passed = false;              // value within limit
  Waiver waiver = Waiver::none;     // a failure that does not count, and why
  bool ok() const { return passed || waiver != Waiver::none; }
  // How far inside the limit, in the check's unit (negative: outside).
  double margin() const { return bound == Bound::at_most ? limit - value : value - limit; }
};

// Every check of one fit, each evaluated (not only up to the first failure).
struct Verdict {
  std::array<CheckResult, kCheckCount> checks{};
  bool passes() const;
  int failures() const;             // checks that are not ok
  const CheckResult& operator[](Check c) const { return checks[static_cast<size_t>(c)]; }
};

// A rule applied to the hypotheses together, with its value and limit (unit: independent
// hypotheses, or q distance for the look-alike gate).
enum class Rule {
  support,     // the winner's independent hypotheses >= 1 + min_support
  rivals,      // the winner's > kRivalEvidenceFactor x the strongest rival group's
  dominance,   // the winner's best min_eigenvalue > kRivalDominanceFactor x the best-conditioned
               // rival group's, itself a slide: every rival discounted (unit: min_eigenvalue)
  look_alike,  // the lead's own place has no look-alike: q distance >= confirm_min_look_alike_q
  peer_look_alike,  // the same in the peer's map, at the lead's peer place (VerifyConfig::peer_look_alike)
  // A tunnel confirmation (min_eigenvalue failed) counts only for a strong lead (strong_lead()),
  // which needs three limits; the rule is recorded under the limit that decided it: the first
  // that fails, in this order, else the fit score.
  strong_lead_eigenvalue,    // the lead's min_eigenvalue >= confirm_lead_eigenvalue
  strong_lead_inlier_ratio,  // the lead's common_inlier_ratio >= confirm_lead_inlier_ratio
  strong_lead,               // the lead's fit_score >= confirm_lead_fit_score
  // The top group's lead passes its context check (context_status()), its own place has no
  // look-alike (look_alike_gate(): in a lattice the surroundings repeat too), and every rival
  // group is conditioned far less on the wide spheres (unit: wide min_eigenvalue).
  context,
};
struct RuleResult {
  Rule rule = Rule::support;
  double value = 0.0;
  double limit = 0.0;
  bool strict = false;              // value > limit (else value >= limit)
  bool applied = false;             // false: not reached (no passing lead)
  bool passed = false;
  double margin() const { return value - limit; }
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
  Verdict verdict;                  // set by judge() / judge_confirmation()
  RuleResult look_alike{Rule::look_alike};  // the look-alike gate, when the merge loop applied it
  ContextFit context;               // the wide fit, when the merge loop asked for one (Rule::context)
  // The same gate at its peer place, in the peer's own map (VerifyConfig::peer_look_alike,
  // peer_look_alike_independence), when the merge loop applied it.
  RuleResult peer_look_alike{Rule::peer_look_alike};
  // How far the wide offset search (VerifyConfig::wide_search) moved this candidate's fit at
  // its peer site before the wide fit that its T12 comes from; negative: its T12 is not
  // from that search.
  double wide_search_moved_m = -1.0;
  bool passes() const { return verdict.passes(); }
};

// The surface check's limit for one fit: max_surface_rms_m, or surface_noise_factor times
// the thicker of the own and the peer surfaces where the fit was measured, whichever is more.
double surface_rms_limit(const Quality& q, const VerifyConfig& config);
// Whether a fit's surface misfit is the surfaces' blur (VerifyConfig::blurred_surface_*),
// from the peer side's figures (Quality::surface_rms_m, surface_bend_m).
bool blurred_surface(const Quality& q, const VerifyConfig& config);

// A fit's explanation of the common volume, taken from the side with fewer points there:
// each point of the sparser map has a point of the denser one next to it when the fit is
// right, the other way round not (a 64-beam peer's points between the rings of a 16-beam
// own map). Equal counts, or the own side not measured: the peer's side (common_inlier_ratio
// and the GICP RMSE).
struct SideFit {
  double inlier_ratio = 0.0;
  double rmse_m = 0.0;
  // The surface check's figure: the peer's (surface_rms_m); for a confirmation, the own
  // side's where confirmation_reads_own_surface() holds.
  double surface_rms_m = 0.0;
  bool own_side = false;            // measured from the own points (Quality::reverse_*)
  bool own_side_surface = false;    // surface_rms_m read from the own side
};
SideFit sparse_side(const Quality& q);

// The lead's information (per inlier) along the direction its tunnel confirmation holds
// least (the weakest eigenvector of the confirmation's `information`): the one direction the
// confirmation leaves to its lead. At least the lead's min_eigenvalue; exactly it where
// either matrix was not measured.
double axis_information(const Quality& lead, const Quality& confirmation);

// Evaluates every check of h's quality (sets h.verdict). A candidate's min_eigenvalue is
// waived (Waiver::wide_conditioned) when VerifyConfig::wide_conditioning is on, its own
// place passed the look-alike gate and its context fit passes (context_status()).
void judge(Hypothesis& h, const VerifyConfig& config);
// Whether h is worth its context fit for the wide-conditioning waiver: a candidate that
// fails min_eigenvalue and no other check.
bool fails_only_conditioning(const Hypothesis& h);
// Whether h is worth the wide offset search (VerifyConfig::wide_search): a candidate that
// fails min_eigenvalue, and no other check than the path's.
bool slid_into_walls(const Hypothesis& h);
// The same for a confirmation of `lead`: min_eigenvalue is waived for a strong lead.
void judge_confirmation(Hypothesis& c, const Hypothesis& lead, const VerifyConfig& config);
// Whether judge_confirmation() reads a confirmation's own side (Quality::reverse_*,
// sparse_side()): under confirm_sparse_side, for one that holds all six directions itself.
// The merge measures that side only where this says it is read.
bool confirmation_reads_own_side(const Quality& q, const VerifyConfig& config);
// Whether judge_confirmation() reads the surface check from the own side too
// (Quality::reverse_surface_*; VerifyConfig::confirm_sparse_surface_inlier_ratio): the own
// side read and the sparser, explaining at least that share, and the fit no slide. The
// merge measures that figure only where this holds.
bool confirmation_reads_own_surface(const Quality& q, const VerifyConfig& config);
bool strong_lead(const Hypothesis& lead, const VerifyConfig& config);
// The same as a rule, for the decision: value and limit are those of the limit that decided
// (Rule::strong_lead_eigenvalue, strong_lead_inlier_ratio or strong_lead, the fit score), so
// that a failed rule always shows a value outside its limit.
// With its tunnel confirmation: the eigenvalue limit applies to the lead's information along
// the confirmation's free axis (axis_information()), and the inlier ratio and fit score are
// taken from the sparser side (sparse_side()). Without: the lead's min_eigenvalue. A lead
// waived Waiver::wide_conditioned: its wide min_eigenvalue against kContextMinEigenvalue.
RuleResult strong_lead_rule(const Hypothesis& lead, const VerifyConfig& config);
RuleResult strong_lead_rule(const Hypothesis& lead, const Hypothesis& confirmation, const VerifyConfig& config);

// The one rule for "which fit is better", used wherever one is chosen: the yaw peaks of a
// candidate, the lead of an agreeing group, the daemon's published result. A fit that
// passes verification beats one that does not; then the higher fit_score.
// fit_score: the share of the common volume explained, less the GICP RMSE as a share of
// twice its limit (so a fit at the RMSE limit loses half an inlier ratio): an inlier ratio
// alone ties between fits that explain everything, an RMSE alone prefers a fit of a
// sliver. Unitless, in [-0.5, 1] for a fit within the RMSE limit.
double fit_score(double common_inlier_ratio, double rmse_m, double max_rmse_m);
bool better(const Hypothesis& a, const Hypothesis& b, const VerifyConfig& config);

// Two T12 agree when they rotate alike and move the peer's data alike: the translation is
// compared where the data is (at `at`, a point of the peer map), not at the peer map's
// origin, which may lie 100 m away and turn a 0.3 deg difference into 0.5 m.
bool agree(const Pose& a, const Pose& b, const Eigen::Vector3d& at, const VerifyConfig& config);
// The same for two local fits at peer sites at_a and at_b, compared at both sites: the
// bounds widen with the distance between the sites (VerifyConfig::bend_*), as drifted maps
// bend. The refinement, which compares fits of one site, uses agree().
bool agree_bent(const Pose& a, const Eigen::Vector3d& at_a, const Pose& b, const Eigen::Vector3d& at_b,
                const VerifyConfig& config);

// How far the maps bend from the lead's one rigid transform: where each agreeing
// hypothesis fits, how far its own T12 puts the data from where the lead's puts it.
struct Bend {
  double translation_m = 0.0;       // the largest, at the supporter's peer site
  double rotation_deg = 0.0;        // the largest rotation between the lead's T12 and a supporter's
  double over_m = 0.0;              // distance from the lead's site to that of the largest translation
  double surface_m = 0.0;           // within the lead's sphere (Quality::surface_bend_m)
};

// The look-alike gate: may the lead be confirmed on spheres its own T12 predicts?
// look_alike_q: distance from the lead's own q to that of the nearest own keyframe more
// than r away (infinity when none).
// The same gate in the peer's map (Rule::peer_look_alike): look_alike_q measured among the
// peer's keyframes around the lead's peer keyframe.
RuleResult look_alike_gate(double look_alike_q, const VerifyConfig& config, Rule rule = Rule::look_alike);

// The context check of one hypothesis (its ContextFit, core/verify/context.hpp). The wide
// spheres hold what a 10 m one cannot: where the tunnel bends, ends or branches. Fitted from
// the right T12 they hold every direction; from a slide, a flip or a turn they match the
// tunnel's walls but not its bends, and the fit is conditioned far less.
// failed: the wide fit moved its T12 beyond the agreement bounds (agree(), at its peer
// site: the surroundings pull it elsewhere), or its min_eigenvalue (per inlier) is under
// kContextMinEigenvalue. Measured (refine_r 25 m at 0.5 m; every passing candidate of the
// scoreboard's balm groups, seeds 20261215 and 7, and of its drift groups and corridor
// sweeps, seed 20261215): balm right fits 13.3-29.7, but for two lone leads with the own
// side at 16 beams (10.0, 10.3); balm wrong fits the wide spheres held 2.9-8.7 (slides
// along the tunnel 2.9-8.7, flips and turns 3.8-8.2; a wrong group of two slides with the
// own side at 16 beams 6.6-6.7). Right fits moved at most 0.27 m / 1.4 deg on balm, 0.40 m
// / 1.8 deg on the drift groups. The simulator's worlds differ: right fits 1.3-50, wrong
// junctions of the corridor grid 3.1-41, flips of the self-similar corridors 43-52, where
// the leads' own places have look-alikes (the gate, see Rule::context).
inline constexpr double kContextMinEigenvalue = 12.0;
// The context rule: a rival group is refuted when the strongest lead, passing its context
// check, is conditioned on the wide spheres more than kContextFactor times as well as the
// rival's wide fit, wherever that converged (unit: wide min_eigenvalue per the rival's).
// Measured (as above): balm right leads against wrong rivals 2.1-10 times (held rivals),
// 0.94 against a wrong rival whose wide fit slid onto the right place (27.9: not refuted);
// wrong leads against wrong rivals 1.3-1.7 (balm, leads under kContextMinEigenvalue),
// 0.98 (corridor grid).
inline constexpr double kContextFactor = 2.0;
ContextStatus context_status(const Hypothesis& h, const VerifyConfig& config);
// ... and only a rival that the surroundings explain worse in both of their data figures:
// a lower wide common_inlier_ratio and a higher wide surface_rms_m than the lead's. Weaker
// conditioning alone is the absence of evidence for the rival; these are evidence against
// it. Measured (as above, and the context rule's refutations): balm's refuted slides, flips
// and turns 0.10-0.38 lower in inlier ratio and 0.003-0.14 m higher in surface RMS than
// the right lead; on the corridor grid (seed 20261215, case 72501 robot2[0,20) <-
// robot1[0,20)) a wrong 180 deg lead conditioned 27.6 against a wrong 90 deg rival's 4.3,
// inlier ratios 0.94 against 0.76, but surface RMS 0.054 against the rival's 0.040: a
// lattice's surroundings fit a turn as tightly as a flip, and the rival stays.
bool explains_worse(const ContextFit& rival, const ContextFit& lead);

enum class Outcome {
  accepted,
  no_keyframes,          // one side has no keyframes yet
  no_hypotheses,         // no candidate could be fitted (no peer sphere, too few points)
  none_passed,           // every fit failed a check
  only_confirmations,    // the strongest group has no candidate of its own to publish
  ambiguous,             // disagreeing transforms pass: the rival rule refused
  unconfirmed,           // the support rule refused: too few independent hypotheses agree
};

// What makes two agreeing hypotheses two opinions rather than one. Different spheres in
// either map, by default. Where the own map repeats the lead's place (its look-alike gate
// fails), one stretch of the peer map fitted to two own spheres is one opinion: a peer
// region that fits one look-alike fits the next as well (the corridor grid published a
// 180 deg flip, 171 m off, on peer keyframes 1 and 2 fitted to own keyframes 26 and 31).
// There only peer sites look_alike_independent_m apart count: the peer map must continue as
// the own map does around the place, beyond the stretch that one sphere holds.
enum class Independence {
  either_map,  // own or peer sites more than independent_m apart
  peer_map,    // peer sites more than look_alike_independent_m apart (the own place has a look-alike)
};
// The independence a group of agreeing hypotheses is counted with: the lead's look-alike
// gate decides (not applied = the own place was not checked: either_map).
Independence independence_for(const Hypothesis& lead, const VerifyConfig& config);
// Whether h's place repeats, as far as the look-alike gates applied to it tell: its own
// gate failed, or (VerifyConfig::peer_look_alike) its peer gate did.
bool place_repeats(const Hypothesis& h, const VerifyConfig& config);

struct Supporter {
  int hypothesis = -1;              // index into the hypotheses decided on
  int candidate = -1;
  bool confirmation = false;
  int own_keyframe = -1, peer_keyframe = -1;
  bool independent = false;         // counted in the evidence (apart from those already counted)
  Verdict verdict;                  // its checks (a confirmation's may carry a waiver)
};

struct Decision {
  Outcome outcome = Outcome::no_hypotheses;
  int accepted = -1;                // index into the hypotheses, -1 = no overlap
  int best = -1;                    // the lead of the strongest group, accepted or not
  int closest = -1;                 // none passed: the fit closest to passing (fewest failures)
  int support = 0;                  // further independent hypotheses that agree with `best`
  int rivals = 0;                   // independent hypotheses of the strongest disagreeing group
  int discounted = 0;               // disagreeing groups that the dominance rule did not count
  int refuted = 0;                  // disagreeing groups that the context rule refuted (decide())
  // The lead of the strongest group, then the fit that stands for each rival group still
  // counted (not discounted, not refuted: its lead, or a confirmation group's best): the
  // context fits the context rule asks for (those not fitted yet are for the merge loop to
  // fit). Empty when no rival is counted, or when the strongest lead's context check failed.
  std::vector<int> contested;
  int groups = 0;                   // disagreeing transforms that pass
  int hypotheses = 0;               // fits decided on (candidates and confirmations)
  std::vector<Supporter> supporters;  // the strongest group, lead first
  RuleResult support_rule{Rule::support};
  RuleResult rival_rule{Rule::rivals};
  RuleResult dominance_rule{Rule::dominance};  // applied when disagreeing groups pass
  // Applied when rival groups pass (not discounted) and the strongest group's lead has a
  // context fit: value is its wide min_eigenvalue (0 when its context check failed), limit
  // kContextFactor times the strongest unrefuted rival's; passed when every rival is refuted.
  RuleResult context_rule{Rule::context};
  RuleResult look_alike{Rule::look_alike};  // `best`'s, when the merge loop applied it
  RuleResult peer_look_alike{Rule::peer_look_alike};  // `best`'s peer gate, likewise
  // Applied when a confirmation of `best` failed min_eigenvalue: whether `best` was strong
  // enough for it to count (strong_lead_rule(): its `rule` names the limit that decided).
  RuleResult strong_lead{Rule::strong_lead};
  Independence independence = Independence::either_map;  // how `support` was counted
  Verdict verdict;                  // `best`'s verdict, else `closest`'s (else empty)
  Bend bend;                        // `best` against the other supporters (zero without `best`)
  bool merged() const { return outcome == Outcome::accepted; }
};

// Picks the hypothesis to publish, or none. It must pass every check. Passing hypotheses
// are grouped by agreement; a wrong place of a self-similar tunnel gives its own transform,
// while the right places agree on one. A group far less conditioned than the best one (the
// dominance rule) is not counted. The strongest group must pass the rival rule and the
// support rule.
Decision decide(const std::vector<Hypothesis>& hypotheses, const VerifyConfig& config);

// The merge loop stops refining once the decision cannot change for the better: accepted,
// unopposed, with settle_support independent hypotheses behind it.
bool settled(const Decision& d, const VerifyConfig& config);
// A lead worth testing where it predicts overlap: passing, unopposed, not settled.
bool wants_confirmation(const Decision& d, const VerifyConfig& config);

const char* to_string(Check c);
const char* to_string(Bound b);
const char* to_string(Waiver w);
const char* to_string(Rule r);
const char* to_string(Outcome o);
const char* to_string(Independence i);
const char* to_string(ContextStatus s);
// One line for logs and test messages (the JSON is daemon/decision_json.hpp).
std::string describe(const Decision& d);

}  // namespace frame
