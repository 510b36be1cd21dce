#include "core/verify/verify.hpp"

#include <algorithm>
#include <sstream>

namespace frame {

Quality quality_of(const GicpResult& r) {
  return {r.fitness, r.rmse_m, r.inlier_ratio, r.min_eigenvalue};
}

void check_thresholds(Hypothesis& h, const VerifyConfig& c) {
  std::ostringstream why;
  if (h.quality.rmse_m > c.max_rmse_m)
    why << "rmse " << h.quality.rmse_m << " m > " << c.max_rmse_m;
  else if (h.quality.inlier_ratio < c.min_inlier_ratio)
    why << "inlier ratio " << h.quality.inlier_ratio << " < " << c.min_inlier_ratio;
  else if (h.quality.surface_rms_m > c.max_surface_rms_m)
    why << "surface rms " << h.quality.surface_rms_m << " m > " << c.max_surface_rms_m << " (a look-alike place?)";
  else if (h.quality.path_collisions > static_cast<size_t>(c.max_path_collisions))
    why << "the peer's path runs into own surfaces (" << h.quality.path_collisions << " of " << h.quality.path_samples
        << " samples within " << c.path_clearance_m << " m)";
  else if (h.quality.min_eigenvalue < c.min_eigenvalue)
    why << "min eigenvalue " << h.quality.min_eigenvalue << " < " << c.min_eigenvalue << " (degenerate, e.g. a straight tunnel)";
  h.failed = why.str();
  h.passes = h.failed.empty();
}

void check_confirmation(Hypothesis& c, const Hypothesis& lead, const VerifyConfig& config) {
  VerifyConfig borrowed = config;
  const bool strong = lead.quality.min_eigenvalue >= config.confirm_lead_eigenvalue &&
                      lead.quality.inlier_ratio >= config.confirm_lead_inlier_ratio;
  if (strong) borrowed.min_eigenvalue = 0.0;
  check_thresholds(c, borrowed);
}

bool agree(const Pose& a, const Pose& b, const Eigen::Vector3d& at, const VerifyConfig& c) {
  return (a * at - b * at).norm() <= c.agree_translation_m && rotation_error_deg(a, b) <= c.agree_rotation_deg;
}

namespace {

// Better first: more of the peer sphere explained, then tighter.
bool better(const Hypothesis& a, const Hypothesis& b) {
  if (a.quality.inlier_ratio != b.quality.inlier_ratio) return a.quality.inlier_ratio > b.quality.inlier_ratio;
  return a.quality.rmse_m < b.quality.rmse_m;
}

bool independent(const Hypothesis& a, const Hypothesis& b, double m) {
  return (a.own_position - b.own_position).norm() > m || (a.peer_position - b.peer_position).norm() > m;
}

// Hypotheses of a group that are mutually independent (greedy, best first): agreement
// between two candidates that cut the same two spheres is no second opinion.
int independent_count(const std::vector<const Hypothesis*>& group, double m) {
  std::vector<const Hypothesis*> kept;
  for (const Hypothesis* h : group)
    if (std::all_of(kept.begin(), kept.end(), [&](const Hypothesis* k) { return independent(*h, *k, m); }))
      kept.push_back(h);
  return static_cast<int>(kept.size());
}

}  // namespace

Decision decide(const std::vector<Hypothesis>& hypotheses, const VerifyConfig& c) {
  Decision d;
  std::vector<const Hypothesis*> passing;
  for (const auto& h : hypotheses)
    if (h.passes) passing.push_back(&h);
  if (passing.empty()) {
    std::ostringstream why;
    why << "no candidate passed verification";
    const auto best = std::min_element(hypotheses.begin(), hypotheses.end(), better);
    if (best != hypotheses.end()) why << " (best: " << best->failed << ")";
    d.reason = why.str();
    return d;
  }
  std::sort(passing.begin(), passing.end(), [](const Hypothesis* a, const Hypothesis* b) { return better(*a, *b); });

  // Greedy clustering by agreement, best hypothesis first: each group is one transform.
  std::vector<std::vector<const Hypothesis*>> groups;
  for (const Hypothesis* h : passing) {
    auto g = std::find_if(groups.begin(), groups.end(),
                          [&](const auto& grp) {
                            const Hypothesis& g = *grp.front();
                            return agree(g.T_own_peer, h->T_own_peer, g.peer_position, c) &&
                                   agree(g.T_own_peer, h->T_own_peer, h->peer_position, c);
                          });
    if (g == groups.end()) groups.push_back({h});
    else g->push_back(h);
  }
  std::vector<int> evidence(groups.size());
  for (size_t i = 0; i < groups.size(); ++i) evidence[i] = independent_count(groups[i], c.independent_m);
  const size_t top = static_cast<size_t>(std::max_element(evidence.begin(), evidence.end()) - evidence.begin());

  int rivals = 0;  // independent hypotheses of the strongest group that disagrees
  for (size_t i = 0; i < groups.size(); ++i)
    if (i != top) rivals = std::max(rivals, evidence[i]);

  d.rivals = rivals;
  // The transform published is a candidate's: a confirmation only backs one.
  const auto lead = std::find_if(groups[top].begin(), groups[top].end(), [](const Hypothesis* h) { return !h->confirmation; });
  std::ostringstream why;
  if (lead == groups[top].end()) {
    d.reason = "only confirmation fits pass";
    return d;
  }
  d.best = static_cast<int>(*lead - hypotheses.data());
  // Two places disagreeing is exactly the self-similar tunnel: publish only when one
  // transform is backed by more than twice the independent evidence of any other (2 vs 1
  // published a 90 deg turn of the corridor grid: its junctions are alike every way).
  if (rivals > 0 && evidence[top] <= 2 * rivals) {
    why << "ambiguous: " << groups.size() << " disagreeing transforms pass the thresholds (" << evidence[top]
        << " vs " << rivals << " independent candidates)";
    d.reason = why.str();
    return d;
  }
  if (evidence[top] < 1 + c.min_support) {
    why << "unconfirmed: " << evidence[top] - 1 << " independent candidate(s) agree, " << c.min_support << " needed";
    d.reason = why.str();
    return d;
  }
  d.accepted = d.best;
  d.support = evidence[top] - 1;
  why << "passed thresholds; " << d.support << " independent candidate(s) agree";
  if (rivals > 0) why << ", " << rivals << " disagreeing candidate(s) outvoted";
  d.reason = why.str();
  return d;
}

}  // namespace frame
