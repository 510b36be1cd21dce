// The merge-quality scoreboard (issue 13): groups of merges with known truth, each counted
// as recall (merged within the group's tolerance, over the cases that truly overlap), wrong
// merges, and the median and p90 of the errors of what merged. One header for the full
// command (bench/bench_scoreboard.cpp) and its short form in the tests
// (tests/test_scoreboard_short.cpp, tests/test_scoreboard_sweeps.cpp), so both judge alike.
//
// Groups:
//   balm-same, balm-own16, balm-peer16, balm-far, balm-both16: two-robot splits of the real
//     balm sequence at a random seam, random roles, the peer's frame moved by a random yaw in
//     [-180, 180) and up to 100 m; own or peer thinned to 16 beams (+-15 deg); keyframes
//     dropped from one side until the nearest cross-robot keyframes are 4-6 m apart; or both
//     robots thinned to 16 beams (a swarm of sparse sensors, not a target of issue 13).
//   drift-0.5%, drift-1%: the simulator's odometry drift, two robots, 30 % shared path. The
//     error is against the start-frame truth at the matched peer keyframe, allowed to be as
//     far off as the drift puts the two maps there (plus the group tolerance).
//   gallery: the simulator's gallery mode (no shared trajectory point).
//   sweep-*: every ordered robot pair and own/peer prefix of a simulated run (what a daemon
//     holds while the robots explore); a pair truly overlaps when some peer keyframe's
//     sphere shares at least half its volume with an own keyframe's (ground truth).
#pragma once

#include "bench/stats.hpp"
#include "core/io/sequence.hpp"
#include "core/pipeline/offline.hpp"
#include "core/scan/sensor.hpp"
#include "core/verify/free_space.hpp"
#include "daemon/sphere_server.hpp"
#include "sim/simulate.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <functional>
#include <random>
#include <string>
#include <unordered_set>
#include <vector>

namespace frame::scoreboard {

// A merge further off than this is a wrong merge: the failure that must never happen.
constexpr double kWrongTranslationM = 1.0;
constexpr double kWrongRotationDeg = 2.0;

// Two equal spheres of radius r share half their volume when their centres are 0.695 r
// apart: (4r + d)(2r - d)^2 / (16 r^3) = 1/2.
constexpr double kHalfVolumeFraction = 0.695;

// A candidate pairs the same place when the truth puts its keyframes this close ...
constexpr double kPlaceM = 5.0;
// ... or, where the two maps' nearest keyframes are farther apart than that (balm-far's
// 4-6 m, the gallery's 6-12 m), within this much of their distance: the nearest pair is the
// place the maps share, and its neighbours along the path see the same sphere.
constexpr double kPlaceSlackM = 2.0;
inline double place_radius(double nearest_m) { return std::max(kPlaceM, nearest_m + kPlaceSlackM); }

// Why a truly overlapping case did not merge right (--diagnose): the first stage of the
// pipeline that lost the right answer.
enum class Failure {
  none,          // merged right, or truly no overlap
  retrieval,     // no candidate paired keyframes of the same place (within CaseResult::place_m)
  registration,  // a candidate paired the place, but none of its fits landed within the tolerance
  verification,  // a fit landed right and was refused: by a check, or by a decision rule
};

inline const char* to_string(Failure f) {
  switch (f) {
    case Failure::none: return "none";
    case Failure::retrieval: return "retrieval";
    case Failure::registration: return "registration";
    case Failure::verification: return "verification";
  }
  return "?";
}

struct CaseResult {
  std::string label;
  bool overlaps = true;          // ground truth says the two sides share a place
  MergeStatus status = MergeStatus::NoOverlap;
  double te = 0, re = 0;         // error against the truth the group judges by (m, deg)
  // The translation error at the peer frame's origin, |t_truth - t|. The balm groups judge
  // where the peer's map is instead (te: RMS over its keyframe positions): their frames are
  // moved up to 100 m from the data, which turns a 0.1 deg rotation error into 0.17 m at the
  // origin, though no point of either map moves that much. The drift groups judge at the
  // matched peer keyframe (judge_drifted()). Elsewhere te equals it.
  double te_origin = 0;
  double allow_t = 0, allow_r = 0;  // within this is right
  bool right = false, wrong = false;
  // Retrieval: a refined candidate paired keyframes of the same place (the truth maps the
  // peer keyframe within place_m of the own one: place_radius() of the case's nearest
  // cross-robot keyframes). Without one, verification had nothing right to accept; with one
  // and no merge, verification (or the fit) refused it.
  double place_m = kPlaceM;
  bool place_found = false;
  Failure failure = Failure::none;
  // Verification only: the checks the right fit failed (one flag per Check), or, when it
  // passed them all, the decision's outcome (unconfirmed, ambiguous, ...).
  std::array<bool, kCheckCount> refused_by{};
  Outcome refused_outcome = Outcome::accepted;
  std::string reason;
  std::vector<std::string> hypotheses;  // one line each, for --diagnose
  double merge_ms = 0;           // MergeTiming::total_ms (issue 12's merge_total), wall
  double merge_cpu_ms = 0;       // CPU time of the process over the merge (every thread)
  size_t submap_bytes = 0;       // the peer spheres requested, as its daemon sends them (merge_counted())
};

// CPU time of the process (ms): on a shared machine wall time mostly measures the others.
inline double process_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return 1e3 * static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_nsec);
}

struct GroupResult {
  std::string name;
  double tol_t = 0.2, tol_r = 1.0;
  std::vector<CaseResult> cases;

  int overlapping() const { return count([](const CaseResult& c) { return c.overlaps; }); }
  int right() const { return count([](const CaseResult& c) { return c.overlaps && c.right; }); }
  int wrong() const { return count([](const CaseResult& c) { return c.wrong; }); }
  int place_found() const { return count([](const CaseResult& c) { return c.overlaps && c.place_found; }); }
  int merged() const { return count([](const CaseResult& c) { return c.status == MergeStatus::Merged; }); }
  double recall() const { return overlapping() ? static_cast<double>(right()) / overlapping() : 0.0; }
  // Quantile q of the errors of the merged cases (translation or rotation; the translation
  // at the peer frame's origin with `origin`).
  double quantile(bool rotation, double q, bool origin = false) const {
    std::vector<double> v;
    for (const CaseResult& c : cases)
      if (c.status == MergeStatus::Merged) v.push_back(rotation ? c.re : origin ? c.te_origin : c.te);
    return bench::quantile(std::move(v), q);
  }
  // Quantile q of merge_total over every case (merged or not: a refusal costs as well).
  double merge_ms_quantile(double q, bool cpu = false) const {
    std::vector<double> v;
    for (const CaseResult& c : cases) v.push_back(cpu ? c.merge_cpu_ms : c.merge_ms);
    return bench::quantile(std::move(v), q);
  }
  int count(const std::function<bool(const CaseResult&)>& f) const {
    return static_cast<int>(std::count_if(cases.begin(), cases.end(), f));
  }
};

inline void print_header() {
  std::printf("%-15s %5s %7s %6s %6s %6s %6s %17s %17s %13s %13s %13s %s\n", "group", "cases", "overlap", "place", "right", "recall",
              "wrong", "median T_e/R_e", "p90 T_e/R_e", "origin p50/90", "merge ms p50/90", "cpu ms p50/90", "tolerance");
}

inline void print_group(const GroupResult& g) {
  std::printf("%-15s %5zu %7d %6d %6d %5.0f%% %6d %8.3f m/%5.2f° %8.3f m/%5.2f° %6.3f/%6.3f %6.0f/%6.0f %6.0f/%6.0f %.2f m / %.1f deg%s\n",
              g.name.c_str(), g.cases.size(), g.overlapping(), g.place_found(), g.right(), 100.0 * g.recall(), g.wrong(),
              g.quantile(false, 0.5), g.quantile(true, 0.5), g.quantile(false, 0.9), g.quantile(true, 0.9),
              g.quantile(false, 0.5, true), g.quantile(false, 0.9, true),
              g.merge_ms_quantile(0.5), g.merge_ms_quantile(0.9), g.merge_ms_quantile(0.5, true), g.merge_ms_quantile(0.9, true), g.tol_t, g.tol_r,
              g.name.rfind("drift", 0) == 0 ? " + the drift at the match" : "");
  std::fflush(stdout);
}

// Where the truly overlapping cases that did not merge right were lost (Failure), and, for
// verification, what refused the right fit: each failed check, or the decision's outcome
// when it passed them all ("accepted" = another fit was published instead).
inline void print_diagnosis(const GroupResult& g) {
  int by_failure[4] = {0, 0, 0, 0};
  int by_check[kCheckCount] = {};
  std::vector<std::pair<Outcome, int>> by_outcome;
  for (const CaseResult& c : g.cases) {
    ++by_failure[static_cast<int>(c.failure)];
    if (c.failure != Failure::verification) continue;
    bool any = false;
    for (size_t i = 0; i < kCheckCount; ++i) by_check[i] += c.refused_by[i], any = any || c.refused_by[i];
    if (any) continue;
    auto it = std::find_if(by_outcome.begin(), by_outcome.end(), [&](const auto& o) { return o.first == c.refused_outcome; });
    if (it == by_outcome.end()) by_outcome.push_back({c.refused_outcome, 1});
    else ++it->second;
  }
  std::printf("%-15s lost %d of %d overlapping: retrieval %d, registration %d, verification %d", g.name.c_str(),
              g.overlapping() - g.right(), g.overlapping(), by_failure[static_cast<int>(Failure::retrieval)],
              by_failure[static_cast<int>(Failure::registration)], by_failure[static_cast<int>(Failure::verification)]);
  std::string why;
  for (size_t i = 0; i < kCheckCount; ++i)
    if (by_check[i]) why += (why.empty() ? "" : ", ") + std::string(to_string(static_cast<Check>(i))) + " " + std::to_string(by_check[i]);
  for (const auto& [o, n] : by_outcome) why += (why.empty() ? "" : ", ") + std::string(to_string(o)) + " " + std::to_string(n);
  std::printf("%s%s%s\n", why.empty() ? "" : " (right fit refused by: ", why.c_str(), why.empty() ? "" : ")");
  std::vector<double> bytes;
  for (const CaseResult& c : g.cases) bytes.push_back(static_cast<double>(c.submap_bytes));
  double sum = 0.0;
  for (double b : bytes) sum += b;
  std::printf("%-15s peer sphere bytes a merge, thinned and coded as its daemon sends them: p50 %.1f KiB, p90 %.1f KiB, mean %.1f KiB\n", g.name.c_str(),
              bench::quantile(bytes, 0.5) / 1024.0, bench::quantile(bytes, 0.9) / 1024.0,
              bytes.empty() ? 0.0 : sum / static_cast<double>(bytes.size()) / 1024.0);
  std::fflush(stdout);
}

inline bool& diagnose() {
  static bool on = false;
  return on;
}

// --only "S1|S2": run only the cases whose label contains one of these (to look at a few
// cases again without the whole group); empty: every case.
inline std::vector<std::string>& only() {
  static std::vector<std::string> labels;
  return labels;
}
inline bool selected(const std::string& label) {
  return only().empty() ||
         std::any_of(only().begin(), only().end(), [&](const std::string& s) { return label.find(s) != std::string::npos; });
}

inline void print_case(const GroupResult& g, const CaseResult& c) {
  if (diagnose() && (!c.right || c.status == MergeStatus::Merged))  // a right merge: what carried it
    for (const std::string& h : c.hypotheses) std::printf("    %s\n", h.c_str());
  if (c.status == MergeStatus::Merged)
    std::printf("  %s %s: T_e %.3f m (origin %.3f m) R_e %.2f deg (allowed %.2f m / %.2f deg)%s%s\n", g.name.c_str(),
                c.label.c_str(), c.te, c.te_origin, c.re, c.allow_t, c.allow_r, c.right ? "" : " NOT RIGHT",
                c.wrong ? " WRONG" : "");
  else
    std::printf("  %s %s: no_overlap%s (%s)%s%s\n", g.name.c_str(), c.label.c_str(), c.overlaps ? "" : " (truly none)",
                c.reason.c_str(), c.failure == Failure::none ? "" : ", lost in ", c.failure == Failure::none ? "" : to_string(c.failure));
  std::fflush(stdout);
}

// --diagnose, the path check: one machine-readable line a fit (PATHFIT), with where its
// path collisions lie relative to the fit's own peer site: along the path (signed, m) and
// in space (peer frame, m), and how deep (the smallest of 0.05 / 0.1 / 0.2 m radii that
// still finds an own point). A fit is right within 0.3 m / 1 deg of `truth_of` at its
// peer site, wrong beyond the wrong-merge bounds, else "mid". `other` says whether it
// passes every check but the path.
using TruthOf = std::function<Pose(const Hypothesis&)>;
inline void print_path_diagnosis(const std::string& group, const CaseResult& c, const RobotMap& own,
                                 const RobotMap& peer, const MergeOutcome& m, const TruthOf& truth_of) {
  if (!diagnose()) return;
  const VerifyConfig vc;
  std::vector<const KeyframeDescriptor*> order;
  for (const auto& k : peer.keyframes) order.push_back(&k);
  std::sort(order.begin(), order.end(), [](auto* a, auto* b) { return a->keyframe < b->keyframe; });
  std::vector<Eigen::Vector3d> path;
  for (const auto* k : order) path.push_back(k->T_map_sensor.translation());
  const std::vector<PathSample> samples = sample_peer_path(path);
  std::string tag = c.label;
  std::replace(tag.begin(), tag.end(), ' ', '_');
  for (size_t k = 0; k < m.hypotheses.size(); ++k) {
    const Hypothesis& h = m.hypotheses[k];
    const Pose truth = truth_of(h);
    const Eigen::Vector3d at = h.peer_position;
    const double et = (truth * at - h.T_own_peer * at).norm(), er = rotation_error_deg(truth, h.T_own_peer);
    const char* cls = et <= 0.3 && er <= 1.0 ? "right" : et > kWrongTranslationM || er > kWrongRotationDeg ? "wrong" : "mid";
    bool other = true;
    for (size_t i = 0; i < kCheckCount; ++i)
      if (static_cast<Check>(i) != Check::path_collisions && !h.verdict.checks[i].ok()) other = false;
    size_t site = 0;
    for (size_t i = 0; i < path.size(); ++i)
      if ((path[i] - at).squaredNorm() < (path[site] - at).squaredNorm()) site = i;
    double site_arc = 0.0;
    for (const PathSample& p : samples)
      if ((p.p - path[site]).squaredNorm() < 1e-12) { site_arc = p.arc_m; break; }
    std::string cols;
    size_t n = 0;
    for (const PathSample& p : samples) {
      const Eigen::Vector3f q = (h.T_own_peer * p.p).cast<float>();
      if (!own.map.occupied_near(q, static_cast<float>(vc.path_clearance_m))) continue;
      ++n;
      const double depth = own.map.occupied_near(q, 0.05f) ? 0.05 : own.map.occupied_near(q, 0.1f) ? 0.1 : 0.2;
      // The nearest own point's direction: vertical (floor, roof) or not (walls).
      Eigen::Vector3f nearest = Eigen::Vector3f::Constant(INFINITY);
      for (const Eigen::Vector3f& o : own.map.sphere(q.cast<double>(), vc.path_clearance_m + 0.1))
        if ((o - q).squaredNorm() < (nearest - q).squaredNorm()) nearest = o;
      const double vertical = std::isfinite(nearest.x()) ? std::abs(nearest.z() - q.z()) / std::max(1e-6f, (nearest - q).norm()) : -1.0;
      char buf[80];
      std::snprintf(buf, sizeof buf, "%s%.1f:%.1f:%.2f:%.2f", cols.empty() ? "" : ",", p.arc_m - site_arc, (p.p - at).norm(),
                    depth, vertical);
      cols += buf;
    }
    const auto sup = std::find_if(m.decision.supporters.begin(), m.decision.supporters.end(),
                                  [&](const Supporter& s) { return s.hypothesis == static_cast<int>(k); });
    const char* role = static_cast<int>(k) == m.decision.accepted ? "accepted"
                       : static_cast<int>(k) == m.decision.best   ? "lead"
                       : sup != m.decision.supporters.end()       ? "support"
                                                                  : "-";
    std::printf("PATHFIT %s %s k=%zu cand=%d conf=%d cls=%s et=%.2f er=%.2f other=%d pass=%d role=%s own=%d peer=%d "
                "noise=%.3f pnoise=%.3f sbend=%.3f n=%zu/%zu cnt=%zu graze=%zu col=%s\n",
                group.c_str(), tag.c_str(), k, h.candidate, h.confirmation ? 1 : 0, cls, et, er, other ? 1 : 0,
                h.passes() ? 1 : 0, role, h.own_keyframe, h.peer_keyframe, h.quality.surface_noise_m, h.quality.peer_noise_m, h.quality.surface_bend_m, n, samples.size(), h.quality.path_collisions, h.quality.path_grazes, cols.empty() ? "-" : cols.c_str());
  }
  std::printf("PATHCASE %s %s status=%s right=%d wrong=%d\n", group.c_str(), tag.c_str(),
              m.status == MergeStatus::Merged ? "merged" : "none", c.right ? 1 : 0, c.wrong ? 1 : 0);
  std::fflush(stdout);
}

// The checks a fit failed, by name ("rmse,min_eigenvalue"), for the diagnosis lines.
inline std::string failed_checks(const Verdict& v) {
  std::string out;
  for (size_t i = 0; i < kCheckCount; ++i)
    if (!v.checks[i].ok()) out += (out.empty() ? "" : ",") + std::string(to_string(static_cast<Check>(i)));
  return out;
}

// Sets c.failure for a truly overlapping case that did not merge right (after judge()'s
// figures): verification when a fit landed right, with what refused the best one (core/verify's
// ranking rule picks it); else registration when a candidate paired the place, retrieval when
// none did. A right fit settles it even when no candidate passed the place check: a pair
// farther apart than place_m whose spheres share the place still fits it.
// `right_fit` says whether one fit landed within the tolerance (default: against `truth`
// within c.allow_t / c.allow_r; the drift groups judge each fit at its own keyframes).
using RightFit = std::function<bool(const Hypothesis&)>;
inline void classify_failure(CaseResult& c, const MergeOutcome& m, const Pose& truth, const RightFit& right_fit = {}) {
  c.failure = Failure::none;
  if (!c.overlaps || c.right) return;
  const VerifyConfig verify;
  const Hypothesis* right = nullptr;
  for (const Hypothesis& h : m.hypotheses)
    if (!h.confirmation &&
        (right_fit ? right_fit(h)
                   : translation_error(truth, h.T_own_peer) <= c.allow_t && rotation_error_deg(truth, h.T_own_peer) <= c.allow_r) &&
        (!right || better(h, *right, verify)))
      right = &h;
  if (!right) {
    c.failure = c.place_found ? Failure::registration : Failure::retrieval;
    return;
  }
  c.failure = Failure::verification;
  for (size_t i = 0; i < kCheckCount; ++i) c.refused_by[i] = !right->verdict.checks[i].ok();
  if (right->passes()) c.refused_outcome = m.decision.outcome;
}

// How far T puts the points `sites` (peer frame) from where the truth does: RMS (m).
inline double error_at(const Pose& truth, const Pose& T, const std::vector<Eigen::Vector3d>& sites) {
  double sum = 0.0;
  for (const Eigen::Vector3d& p : sites) sum += (truth * p - T * p).squaredNorm();
  return sites.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(sites.size()));
}

// Judges a merge against one truth: right within (allow_t, allow_r), wrong beyond the
// wrong-merge bounds. The translation error is taken at `sites` (peer frame; see
// CaseResult::te), or at the peer frame's origin when there are none.
inline void judge(CaseResult& c, const MergeOutcome& m, const Pose& truth, double allow_t, double allow_r,
                  const std::vector<Eigen::Vector3d>& sites = {}) {
  for (size_t k = 0; k < m.hypotheses.size(); ++k) {
    const Hypothesis& h = m.hypotheses[k];
    // The decision's part in it: the lead of the strongest group, or one of its supporters
    // (counted as independent evidence or not).
    const auto sup = std::find_if(m.decision.supporters.begin(), m.decision.supporters.end(),
                                  [&](const Supporter& s) { return s.hypothesis == static_cast<int>(k); });
    const char* role = sup == m.decision.supporters.end() ? ""
                       : static_cast<int>(k) == m.decision.best ? " LEAD"
                       : sup->independent ? " SUPPORT" : " support(dependent)";
    // A confirmation's line gives its lead's information along the confirmation's weakest axis.
    double axis = -1.0;
    if (h.confirmation)
      for (const Hypothesis& l : m.hypotheses)
        if (!l.confirmation && l.candidate == h.candidate) axis = axis_information(l.quality, h.quality);
    char buf[560];
    std::snprintf(buf, sizeof buf,
                  "%s own %d peer %d d_q %.3f yaw %.1f: T_e %.2f m R_e %.2f deg, rmse %.3f inl %.2f surf %.3f noise %.3f "
                  "peer %.3f bend %.3f eig %.2f path %zu/%zu pts %zu/%zu la %.2f own-side %zu/%zu inl %.2f rmse %.3f "
                  "axis %.2f %s%s",
                  h.confirmation ? "confirm" : "cand", h.own_keyframe, h.peer_keyframe, h.descriptor_distance,
                  h.yaw_deg, sites.empty() ? translation_error(truth, h.T_own_peer) : error_at(truth, h.T_own_peer, sites),
                  rotation_error_deg(truth, h.T_own_peer),
                  h.quality.rmse_m, h.quality.common_inlier_ratio, h.quality.surface_rms_m, h.quality.surface_noise_m,
                  h.quality.peer_noise_m, h.quality.surface_bend_m, h.quality.min_eigenvalue, h.quality.path_collisions, h.quality.path_samples, h.own_points,
                  h.peer_points, h.look_alike.applied ? h.look_alike.value : -1.0, h.quality.reverse_common_points,
                  h.quality.common_points, h.quality.reverse_inlier_ratio, h.quality.reverse_rmse_m, axis,
                  h.passes() ? "pass" : failed_checks(h.verdict).c_str(), role);
    std::string line = buf;
    {  // the look-alike gate in the peer's map, when applied
      char la[64];
      std::snprintf(la, sizeof la, " pla %.2f", h.peer_look_alike.applied ? h.peer_look_alike.value : -1.0);
      line += la;
    }
    if (h.quality.reverse_surface_points > 0) {  // the surface check from the own side, when measured
      char os[64];
      std::snprintf(os, sizeof os, " own-surf %.3f/%zu", h.quality.reverse_surface_rms_m,
                    h.quality.reverse_surface_points);
      line += os;
    }
    if (h.wide_search_moved_m >= 0.0) {  // its T12 from the wide offset search
      char ws[80];
      std::snprintf(ws, sizeof ws, " wide-search %.2f m kf %.2f m", h.wide_search_moved_m,
                    (h.T_own_peer * h.peer_position - h.own_position).norm());
      line += ws;
    }
    if (h.context.fitted) {  // the context fit (Rule::context), when one was made
      const VerifyConfig vc;
      char ctx[200];
      std::snprintf(ctx, sizeof ctx, " | ctx moved %.2f m %.2f deg rmse %.3f inl %.2f surf %.3f eig %.2f path %zu pts %zu/%zu %s",
                    h.context.moved_m, h.context.moved_deg, h.context.rmse_m, h.context.common_inlier_ratio,
                    h.context.surface_rms_m, h.context.min_eigenvalue, h.context.path_collisions, h.context.own_points,
                    h.context.peer_points, to_string(context_status(h, vc)));
      line += ctx;
    }
    c.hypotheses.push_back(line);
    if (!h.confirmation && (truth * h.peer_position - h.own_position).norm() <= c.place_m) c.place_found = true;
  }
  c.status = m.status;
  c.merge_ms = m.timing.total_ms;
  c.submap_bytes = m.submap_bytes;
  c.reason = describe(m.decision);
  c.allow_t = allow_t, c.allow_r = allow_r;
  if (m.status == MergeStatus::Merged) {
    c.te_origin = translation_error(truth, m.T_own_peer);
    c.te = sites.empty() ? c.te_origin : error_at(truth, m.T_own_peer, sites);
    c.re = rotation_error_deg(truth, m.T_own_peer);
    c.right = c.te <= allow_t && c.re <= allow_r;
    // Wrong wherever it is measured: a merge off by more at the origin than at the data
    // still moves the far end of a larger map as much.
    c.wrong = std::max(c.te, c.te_origin) > kWrongTranslationM || c.re > kWrongRotationDeg;
  }
  if (sites.empty()) classify_failure(c, m, truth);
  else
    classify_failure(c, m, truth, [&](const Hypothesis& h) {
      return error_at(truth, h.T_own_peer, sites) <= c.allow_t && rotation_error_deg(truth, h.T_own_peer) <= c.allow_r;
    });
}

// A merge of two recorded sides as `frame merge` makes it (the offline merge's spheres), its
// submap_bytes the bytes the peer's daemon would send for the spheres asked for, thinned and
// coded (daemon::counted_peer), rather than their raw points: the figure `frame merge`
// reports and issue 12's byte target reads. The bytes are counted after the merge, so that
// *cpu_ms (the merge's process CPU) holds no sender's work.
inline MergeOutcome merge_counted(const RobotMap& own, const RobotMap& peer, const DescriptorBackend& backend,
                                  const MergeConfig& config, double* cpu_ms = nullptr) {
  const SphereRequest spheres = peer_spheres(peer);
  std::vector<std::pair<int, double>> asked;
  const double cpu0 = process_cpu_ms();
  MergeOutcome m = merge_maps(
      own, peer.keyframes,
      [&](int keyframe, double r) {
        asked.emplace_back(keyframe, r);
        return spheres(keyframe, r);
      },
      backend, config);
  if (cpu_ms) *cpu_ms = process_cpu_ms() - cpu0;
  size_t wire = 0;
  const SphereRequest count = daemon::counted_peer(peer, daemon::reply_params(config), &wire);
  for (const auto& [keyframe, r] : asked) count(keyframe, r);
  m.submap_bytes = wire;
  return m;
}

// ---------------------------------------------------------------------------- balm

enum class BalmKind { Same, Own16, Peer16, Far, Both16 };

inline const char* balm_name(BalmKind k) {
  switch (k) {
    case BalmKind::Same: return "balm-same";
    case BalmKind::Own16: return "balm-own16";
    case BalmKind::Peer16: return "balm-peer16";
    case BalmKind::Far: return "balm-far";
    case BalmKind::Both16: return "balm-both16";
  }
  return "?";
}

// Every scan of the sequence, described once for the 64-beam sensor and once thinned to
// 16 beams: descriptors depend only on a keyframe's roll and pitch, which no split or
// reframing changes, so the splits only rebuild the maps.
struct BalmData {
  std::vector<Pose> poses;  // T_world_sensor
  std::vector<Cloud> scans, scans16;
  std::vector<Descriptor> d64, d16;
};

inline BalmData load_balm(const std::string& dir, const DescriptorBackend& backend) {
  const Sequence seq = open_sequence(dir);
  BalmData b;
  const size_t n = seq.poses.size();
  b.poses = seq.poses;
  b.scans.resize(n), b.scans16.resize(n), b.d64.resize(n), b.d16.resize(n);
#pragma omp parallel for schedule(dynamic)
  for (size_t k = 0; k < n; ++k) {
    b.scans[k] = load_scan(seq, k);
    b.scans16[k] = thin_to_beams(b.scans[k], 16, -15.0, 15.0);
    b.d64[k] = backend.compute(b.scans[k], b.poses[k], SensorInfo{});
    b.d16[k] = backend.compute(b.scans16[k], b.poses[k], SensorInfo{});
  }
  return b;
}

// One robot of a split: keyframes `ids` (in order), 16 beams or 64, in the frame
// X * inv(L_first), L_first the levelled frame of its first scan (as a LIO SLAM's).
inline RobotMap balm_robot(const BalmData& b, const std::vector<size_t>& ids, bool thin, const Pose& X) {
  RobotMap r;
  r.map = VoxelMap(0.1);
  const Pose frame = X * leveled_frame(b.poses[ids.front()]).inverse();
  for (size_t k : ids) {
    const Pose T = frame * b.poses[k];
    r.map.insert(thin ? b.scans16[k] : b.scans[k], T);
    r.keyframes.push_back({static_cast<int>(k), T, thin ? b.d16[k] : b.d64[k]});
  }
  return r;
}

inline Pose random_frame(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> yaw(-M_PI, M_PI), unit(-1.0, 1.0);
  Eigen::Vector3d t;
  do t = Eigen::Vector3d(unit(rng), unit(rng), 0.0); while (t.norm() > 1.0);
  t *= 100.0;
  t.z() = 5.0 * unit(rng);
  Pose X = Pose::Identity();
  X.linear() = Rz(yaw(rng));
  X.translation() = t;
  return X;
}

inline double nearest_between(const BalmData& b, const std::vector<size_t>& s, const std::vector<size_t>& t) {
  double best = INFINITY;
  for (size_t i : s)
    for (size_t j : t) best = std::min(best, (b.poses[i].translation() - b.poses[j].translation()).norm());
  return best;
}

// Fraction of the peer's 0.5 m voxels (world frame) that the own side also holds: the
// ground truth of "these two maps share a place".
inline double shared_voxels(const BalmData& b, const std::vector<size_t>& own, const std::vector<size_t>& peer,
                            bool own16, bool peer16) {
  auto voxels = [&](const std::vector<size_t>& ids, bool thin) {
    std::unordered_set<uint64_t> v;
    for (size_t k : ids) {
      const Eigen::Isometry3f T = b.poses[k].cast<float>();
      for (const auto& p : thin ? b.scans16[k] : b.scans[k]) v.insert(voxel_key(T * p, 2.0f));
    }
    return v;
  };
  const auto o = voxels(own, own16), p = voxels(peer, peer16);
  size_t shared = 0;
  for (uint64_t k : p) shared += o.count(k);
  return p.empty() ? 0.0 : static_cast<double>(shared) / p.size();
}

struct BalmSplit {
  std::vector<size_t> own, peer;
  bool own16 = false, peer16 = false;
  Pose X = Pose::Identity();  // the peer's frame moved: p_moved = X * p_peer
  std::string label;
};

// A random split of kind k: a seam in [30, n - 30), A before it and B after, roles at
// random. For Far, the keyframes of one side (at random) within d of the other side are
// dropped, d uniform in [4, 6) m, and the split is redrawn unless the nearest cross-robot
// keyframes end up 4-6 m apart with >= 20 keyframes left.
inline BalmSplit random_balm_split(const BalmData& b, BalmKind kind, std::mt19937_64& rng) {
  const size_t n = b.poses.size();
  for (;;) {
    std::uniform_int_distribution<size_t> seam_d(30, n - 30);
    const size_t seam = seam_d(rng);
    const bool a_is_own = std::uniform_int_distribution<int>(0, 1)(rng) == 1;
    std::vector<size_t> A, B;
    for (size_t k = 0; k < n; ++k) (k < seam ? A : B).push_back(k);
    BalmSplit s;
    s.own = a_is_own ? A : B;
    s.peer = a_is_own ? B : A;
    s.own16 = kind == BalmKind::Own16 || kind == BalmKind::Both16;
    s.peer16 = kind == BalmKind::Peer16 || kind == BalmKind::Both16;
    s.X = random_frame(rng);
    char buf[160];
    std::snprintf(buf, sizeof buf, "seam %zu, own %s", seam, a_is_own ? "A" : "B");
    s.label = buf;
    if (kind == BalmKind::Far) {
      const double d = std::uniform_real_distribution<double>(4.0, 6.0)(rng);
      const bool thin_peer = std::uniform_int_distribution<int>(0, 1)(rng) == 1;
      std::vector<size_t>& cut = thin_peer ? s.peer : s.own;
      const std::vector<size_t>& other = thin_peer ? s.own : s.peer;
      std::vector<size_t> kept;
      for (size_t k : cut)
        if (nearest_between(b, {k}, other) >= d) kept.push_back(k);
      cut = kept;
      if (cut.size() < 20) continue;
      const double nearest = nearest_between(b, s.own, s.peer);
      if (nearest < 4.0 || nearest > 6.0) continue;
      std::snprintf(buf, sizeof buf, ", %s dropped to %zu keyframes, nearest %.2f m", thin_peer ? "peer" : "own",
                    cut.size(), nearest);
      s.label += buf;
    }
    // A split whose sides share less than this of the peer's voxels is not a case of the
    // group (balm's figure-eight makes this rare).
    if (shared_voxels(b, s.own, s.peer, s.own16, s.peer16) < 0.2) continue;
    return s;
  }
}

// The truth of split s: the peer frame as the own one sees it (both leveled at their first
// keyframe, the peer's moved by s.X).
inline Pose balm_truth(const BalmData& b, const BalmSplit& s) {
  return leveled_frame(b.poses[s.own.front()]).inverse() * leveled_frame(b.poses[s.peer.front()]) * s.X.inverse();
}

// Split s as two robots: the own map in its own frame, the peer's moved by s.X, and the
// truth that relates them (balm_truth()).
struct BalmCase {
  RobotMap own, peer;
  Pose truth;
};
inline BalmCase balm_case(const BalmData& b, const BalmSplit& s) {
  return {balm_robot(b, s.own, s.own16, Pose::Identity()), balm_robot(b, s.peer, s.peer16, s.X), balm_truth(b, s)};
}

// The index-th split (from 0) that run_balm_group() draws for `kind` from `seed`: a test
// takes one scoreboard case by its place in the group.
inline BalmSplit nth_balm_split(const BalmData& b, BalmKind kind, uint64_t seed, int index) {
  std::mt19937_64 rng(seed);
  BalmSplit s;
  for (int i = 0; i <= index; ++i) s = random_balm_split(b, kind, rng);
  return s;
}

inline GroupResult run_balm_group(const BalmData& b, BalmKind kind, int cases, uint64_t seed,
                                  const DescriptorBackend& backend, const MergeConfig& config, bool verbose) {
  GroupResult g;
  g.name = balm_name(kind);
  g.tol_t = 0.20, g.tol_r = 1.0;
  std::mt19937_64 rng(seed);
  for (int i = 0; i < cases; ++i) {
    const BalmSplit s = random_balm_split(b, kind, rng);
    if (!selected(s.label)) continue;
    const auto [own, peer, truth] = balm_case(b, s);
    double cpu_ms = 0.0;
    const MergeOutcome m = merge_counted(own, peer, backend, config, &cpu_ms);
    CaseResult c;
    c.merge_cpu_ms = cpu_ms;
    c.label = s.label;
    c.place_m = place_radius(nearest_between(b, s.own, s.peer));
    std::vector<Eigen::Vector3d> sites;
    for (const KeyframeDescriptor& k : peer.keyframes) sites.push_back(k.T_map_sensor.translation());
    judge(c, m, truth, g.tol_t, g.tol_r, sites);
    g.cases.push_back(c);
    if (verbose) print_case(g, c);
  }
  return g;
}

// ---------------------------------------------------------------------------- simulator

// Robot r's side after its first n keyframes, with the poses it wrote (drift included).
inline RobotMap sim_robot(const sim::SimOutput& s, size_t r, const DescriptorBackend& backend, size_t n = SIZE_MAX) {
  const sim::SimRobot& robot = s.robots[r];
  const std::vector<Pose> poses(robot.poses.begin(), robot.poses.begin() + std::min(n, robot.poses.size()));
  const SensorInfo sensor = robot.lidar.sensor_info();
  return build_robot_map([&](size_t k) { return robot.scans[k].points; }, poses, sensor, backend, {});
}

// The nearest distance between robot a's first na keyframes and robot b's first nb (exact positions).
inline double nearest_between(const sim::SimOutput& s, size_t a, size_t na, size_t b, size_t nb) {
  double best = INFINITY;
  for (size_t i = 0; i < std::min(na, s.robots[a].poses_gt.size()); ++i)
    for (size_t j = 0; j < std::min(nb, s.robots[b].poses_gt.size()); ++j)
      best = std::min(best, (s.robots[a].T_world_sensor(i).translation() - s.robots[b].T_world_sensor(j).translation()).norm());
  return best;
}

// Whether two keyframe sets that come this near share a place: a keyframe pair whose
// spheres of radius r share at least half their volume.
inline bool truly_overlap(double nearest_m, double r) { return nearest_m <= kHalfVolumeFraction * r; }

// The map-to-map transform that the drifted maps really have at own keyframe i and peer
// keyframe j: own drifted <- own exact <- world <- peer exact <- peer drifted.
inline Pose local_truth(const sim::SimOutput& s, size_t own, int i, size_t peer, int j) {
  const sim::SimRobot &o = s.robots[own], &p = s.robots[peer];
  return o.poses[i] * o.poses_gt[i].inverse() * sim::ground_truth_between(s, own, peer) * p.poses_gt[j] *
         p.poses[j].inverse();
}

// With drift, the own map holds a place it passed twice twice, the passes apart by the
// drift between them, and a sphere cut at one pass holds the other: a fit may align the peer
// to either. The local truth is taken at the fit's own keyframe; this is the own keyframe of
// another pass through the sphere (within r of it, more than 2 r from it along the own path)
// whose local truth the fit is nearest to, in rotation (keyframe -1: no other pass).
struct OtherPass {
  int keyframe = -1;
  double apart_m = 0.0, arc_m = 0.0;  // from the fit's own keyframe: in the own map, along the own path
  double error_m = 0.0, error_deg = 0.0;  // the fit against the local truth there, at the peer site
};
inline OtherPass other_pass(const sim::SimOutput& s, const Hypothesis& h, double r) {
  const std::vector<Pose>& poses = s.robots[0].poses;
  OtherPass out;
  if (h.own_keyframe < 0 || static_cast<size_t>(h.own_keyframe) >= poses.size()) return out;
  std::vector<double> arc(poses.size(), 0.0);
  for (size_t i = 1; i < poses.size(); ++i) arc[i] = arc[i - 1] + (poses[i].translation() - poses[i - 1].translation()).norm();
  const Eigen::Vector3d at = h.peer_position;
  for (size_t j = 0; j < poses.size(); ++j) {
    const double apart = (poses[j].translation() - poses[h.own_keyframe].translation()).norm();
    const double along = std::abs(arc[j] - arc[h.own_keyframe]);
    if (apart > r || along <= 2.0 * r) continue;
    const Pose local = local_truth(s, 0, static_cast<int>(j), 1, h.peer_keyframe);
    const double deg = rotation_error_deg(local, h.T_own_peer);
    if (out.keyframe < 0 || deg < out.error_deg)
      out = {static_cast<int>(j), apart, along, (local * at - h.T_own_peer * at).norm(), deg};
  }
  return out;
}

// A merge of drifted maps, judged at its matched peer keyframe `site` (peer map frame):
// right within the tolerance plus the drift there (the start-frame truth against `local`,
// the local truth at the matched keyframes), wrong when off the local truth there by more
// than the wrong-merge bounds. Right and wrong are so read at one place, where the drift is
// reported: at the peer frame's origin, far from the place, a fit's small rotation error
// reads as an offset that the drift allowed there does not cover.
inline void judge_drifted(CaseResult& c, const MergeOutcome& m, const Pose& truth, const Pose& local,
                          const Eigen::Vector3d& site, double tol_t, double tol_r) {
  const std::vector<Eigen::Vector3d> at{site};
  judge(c, m, truth, tol_t + error_at(truth, local, at), tol_r + rotation_error_deg(truth, local), at);
  if (m.status == MergeStatus::Merged)
    c.wrong = error_at(local, m.T_own_peer, at) > kWrongTranslationM ||
              rotation_error_deg(local, m.T_own_peer) > kWrongRotationDeg;
}

// Two-robot simulated runs, one case each seed (own = robot 1, peer = robot 2), drifted
// ones judged by judge_drifted().
inline GroupResult run_sim_pairs(const std::string& name, const sim::SimConfig& base, const std::vector<uint64_t>& seeds,
                                 double tol_t, double tol_r, const DescriptorBackend& backend,
                                 const MergeConfig& config, bool verbose) {
  GroupResult g;
  g.name = name;
  g.tol_t = tol_t, g.tol_r = tol_r;
  for (uint64_t seed : seeds) {
    sim::SimConfig c = base;
    c.seed = seed;
    if (!selected("seed " + std::to_string(seed))) continue;
    const sim::SimOutput s = sim::simulate(c);
    const RobotMap own = sim_robot(s, 0, backend), peer = sim_robot(s, 1, backend);
    const Pose truth = sim::ground_truth_between(s, 0, 1);
    double cpu_ms = 0.0;
    const MergeOutcome m = merge_counted(own, peer, backend, config, &cpu_ms);
    CaseResult cr;
    cr.merge_cpu_ms = cpu_ms;
    cr.label = "seed " + std::to_string(seed);
    // Overlap and gallery modes make the two robots see a common place by construction;
    // the sphere-volume rule would miss the gallery's (its robot stops >= 3 m before the
    // main drift's wall, looking in: no keyframe within 0.695 r of robot 1's).
    cr.overlaps = true;
    cr.place_m = place_radius(nearest_between(s, 0, SIZE_MAX, 1, SIZE_MAX));
    if (m.status == MergeStatus::Merged && c.drift > 0)
      judge_drifted(cr, m, truth, local_truth(s, 0, m.match.own_keyframe, 1, m.match.peer_keyframe),
                    s.robots[1].poses[m.match.peer_keyframe].translation(), tol_t, tol_r);
    else
      judge(cr, m, truth, tol_t, tol_r);
    if (c.drift > 0)  // the diagnosis lines: each fit against the local truth at its own keyframes
      for (size_t k = 0; k < m.hypotheses.size() && k < cr.hypotheses.size(); ++k) {
        const Hypothesis& h = m.hypotheses[k];
        const Pose local = local_truth(s, 0, h.own_keyframe, 1, h.peer_keyframe);
        const Eigen::Vector3d at = h.peer_position;
        char buf[96];
        std::snprintf(buf, sizeof buf, ", local %.2f m / %.2f deg%s", (local * at - h.T_own_peer * at).norm(),
                      rotation_error_deg(local, h.T_own_peer), static_cast<int>(k) == m.decision.accepted ? " ACCEPTED" : "");
        cr.hypotheses[k] += buf;
        if (const OtherPass o = other_pass(s, h, config.sphere.r); o.keyframe >= 0) {
          std::snprintf(buf, sizeof buf, ", other pass kf %d (%.1f m off, %.0f m along the path): %.2f m / %.2f deg", o.keyframe,
                        o.apart_m, o.arc_m, o.error_m, o.error_deg);
          cr.hypotheses[k] += buf;
        }
        if (m.decision.best >= 0 && static_cast<int>(k) != m.decision.best && h.passes()) {  // the bend to the lead
          const Hypothesis& l = m.hypotheses[m.decision.best];
          std::snprintf(buf, sizeof buf, ", to lead %.1f m apart: %.2f m / %.2f deg", (at - l.peer_position).norm(),
                        std::max((l.T_own_peer * at - h.T_own_peer * at).norm(),
                                 (l.T_own_peer * l.peer_position - h.T_own_peer * l.peer_position).norm()),
                        rotation_error_deg(l.T_own_peer, h.T_own_peer));
          cr.hypotheses[k] += buf;
        }
      }
    if (c.drift > 0)  // each fit judged as a merge would be: with the drift at its own keyframes
      classify_failure(cr, m, truth, [&](const Hypothesis& h) {
        const Pose local = local_truth(s, 0, h.own_keyframe, 1, h.peer_keyframe);
        const std::vector<Eigen::Vector3d> at{h.peer_position};
        return error_at(truth, h.T_own_peer, at) <= tol_t + error_at(truth, local, at) &&
               rotation_error_deg(truth, h.T_own_peer) <= tol_r + rotation_error_deg(truth, local);
      });
    if (m.status == MergeStatus::Merged && c.drift > 0 && m.decision.accepted >= 0) {  // the published T12, likewise
      Hypothesis published = m.hypotheses[m.decision.accepted];
      published.T_own_peer = m.T_own_peer;
      const Pose local = local_truth(s, 0, published.own_keyframe, 1, published.peer_keyframe);
      const Eigen::Vector3d at = published.peer_position;
      char buf[200];
      int n = std::snprintf(buf, sizeof buf, "published T12: local %.2f m / %.2f deg", (local * at - m.T_own_peer * at).norm(),
                            rotation_error_deg(local, m.T_own_peer));
      if (const OtherPass o = other_pass(s, published, config.sphere.r); o.keyframe >= 0 && n > 0)
        std::snprintf(buf + n, sizeof buf - n, ", other pass kf %d: %.2f m / %.2f deg", o.keyframe, o.error_m, o.error_deg);
      cr.hypotheses.push_back(buf);
    }
    print_path_diagnosis(name, cr, own, peer, m, [&](const Hypothesis& h) {
      return c.drift > 0 ? local_truth(s, 0, h.own_keyframe, 1, h.peer_keyframe) : truth;
    });
    g.cases.push_back(cr);
    if (verbose) print_case(g, cr);
  }
  return g;
}

// Every ordered robot pair, every own/peer prefix of one simulated run, appended to g.
inline void sweep_prefixes(GroupResult& g, const sim::SimOutput& s, const std::vector<size_t>& prefixes,
                           const DescriptorBackend& backend, const MergeConfig& config, bool verbose,
                           const std::string& tag) {
  const size_t n = s.robots.size();
  std::vector<std::vector<RobotMap>> maps(n);
  for (size_t r = 0; r < n; ++r)
    for (size_t k : prefixes) maps[r].push_back(sim_robot(s, r, backend, k));
  for (size_t own = 0; own < n; ++own)
    for (size_t peer = 0; peer < n; ++peer) {
      if (own == peer) continue;
      const Pose truth = sim::ground_truth_between(s, own, peer);
      for (size_t i = 0; i < prefixes.size(); ++i)
        for (size_t j = 0; j < prefixes.size(); ++j) {
          CaseResult c;
          c.label = tag + " robot" + std::to_string(own + 1) + "[0," + std::to_string(prefixes[i]) + ") <- robot" +
                    std::to_string(peer + 1) + "[0," + std::to_string(prefixes[j]) + ")";
          if (!selected(c.label)) continue;
          const double nearest = nearest_between(s, own, prefixes[i], peer, prefixes[j]);
          c.overlaps = truly_overlap(nearest, config.sphere.r);
          c.place_m = place_radius(nearest);
          const MergeOutcome m = merge_counted(maps[own][i], maps[peer][j], backend, config);
          judge(c, m, truth, g.tol_t, g.tol_r);
          print_path_diagnosis(g.name, c, maps[own][i], maps[peer][j], m, [&](const Hypothesis&) { return truth; });
          g.cases.push_back(c);
          if (verbose && (c.status == MergeStatus::Merged || c.overlaps)) print_case(g, c);
        }
    }
}

inline sim::SimConfig sweep_config(uint64_t seed, sim::WorldType world, int robots, int keyframes) {
  sim::SimConfig c;
  c.seed = seed;
  c.robots = robots;
  c.sensors = {"vlp16", "os1-64", "vlp16-hires"};
  c.keyframes = keyframes;
  c.overlap = 0.4;
  c.world.type = world;
  return c;
}

// The drift and gallery groups' simulator settings: the CLI's defaults but for the mode,
// the drift and a shorter run (two robots, 30 % shared path).
inline sim::SimConfig pair_config(double drift, sim::PathMode mode, int keyframes) {
  sim::SimConfig c;
  c.robots = 2;
  c.keyframes = keyframes;
  c.overlap = 0.3;
  c.drift = drift;
  c.mode = mode;
  return c;
}

}  // namespace frame::scoreboard
