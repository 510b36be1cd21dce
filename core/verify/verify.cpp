#include "core/verify/verify.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <iterator>
#include <cmath>
#include <sstream>

namespace frame {

bool Verdict::passes() const {
  return std::all_of(checks.begin(), checks.end(), [](const CheckResult& c) { return c.ok(); });
}

int Verdict::failures() const {
  return static_cast<int>(std::count_if(checks.begin(), checks.end(), [](const CheckResult& c) { return !c.ok(); }));
}

namespace {

CheckResult evaluate(Check check, double value, double limit, Bound bound) {
  CheckResult r;
  r.check = check;
  r.value = value;
  r.limit = limit;
  r.bound = bound;
  r.passed = bound == Bound::at_most ? value <= limit : value >= limit;
  return r;
}

}  // namespace

double surface_rms_limit(const Quality& q, const VerifyConfig& c) {
  return std::max(c.max_surface_rms_m, c.surface_noise_factor * std::max(q.surface_noise_m, q.peer_noise_m));
}

bool blurred_surface(const Quality& q, const VerifyConfig& c) {
  // The patches' offsets tell blur from an offset only where they hold most of the misfit's
  // sample: a sparse fit's small patches carry no mean (kMinPatchInliers).
  const bool bend_measured = q.surface_bend_points > 0 && 2 * q.surface_bend_points >= q.surface_points;
  return c.blurred_surface_bend_share > 0.0 && bend_measured &&
         q.surface_bend_m <= c.blurred_surface_bend_share * q.surface_rms_m &&
         q.surface_rms_m <= c.blurred_surface_max_factor * surface_rms_limit(q, c);
}

namespace {

SideFit peer_side(const Quality& q) { return {q.common_inlier_ratio, q.rmse_m, q.surface_rms_m, false}; }

// side: where the RMSE, the inlier ratio and the surface RMS are read (sparse_side() for a
// confirmation under VerifyConfig::confirm_sparse_side, else the peer's side: the GICP RMSE,
// common_inlier_ratio and surface_rms_m). The surface limit is the same from either side:
// it follows the thicker of the two maps.
Verdict verdict_of(const Quality& q, const VerifyConfig& c, const SideFit& side) {
  Verdict v;
  auto set = [&](Check check, double value, double limit, Bound bound) {
    v.checks[static_cast<size_t>(check)] = evaluate(check, value, limit, bound);
  };
  set(Check::rmse, side.rmse_m, c.max_rmse_m, Bound::at_most);
  set(Check::common_inlier_ratio, side.inlier_ratio, c.min_inlier_ratio, Bound::at_least);
  set(Check::surface_rms, side.surface_rms_m, surface_rms_limit(q, c), Bound::at_most);
  set(Check::path_collisions, static_cast<double>(q.path_collisions), c.max_path_collisions, Bound::at_most);
  set(Check::min_eigenvalue, q.min_eigenvalue, c.min_eigenvalue, Bound::at_least);
  CheckResult& surface = v.checks[static_cast<size_t>(Check::surface_rms)];
  if (!surface.passed && !side.own_side_surface && blurred_surface(q, c)) surface.waiver = Waiver::blurred_surface;
  return v;
}

}  // namespace

void judge(Hypothesis& h, const VerifyConfig& c) {
  h.verdict = verdict_of(h.quality, c, peer_side(h.quality));
  CheckResult& eig = h.verdict.checks[static_cast<size_t>(Check::min_eigenvalue)];
  const bool gate_passed = h.look_alike.applied && h.look_alike.passed;
  if (!eig.passed && c.wide_conditioning && !h.confirmation && gate_passed &&
      context_status(h, c) == ContextStatus::passed)
    eig.waiver = Waiver::wide_conditioned;
}

bool fails_only_conditioning(const Hypothesis& h) {
  if (h.confirmation || h.verdict[Check::min_eigenvalue].ok()) return false;
  return h.verdict.failures() == 1;
}

bool slid_into_walls(const Hypothesis& h) {
  if (h.confirmation || h.verdict[Check::min_eigenvalue].ok()) return false;
  const int path = h.verdict[Check::path_collisions].ok() ? 0 : 1;
  return h.verdict.failures() == 1 + path;
}

SideFit sparse_side(const Quality& q) {
  if (q.reverse_common_points > 0 && q.reverse_common_points < q.common_points)
    return {q.reverse_inlier_ratio, q.reverse_rmse_m, q.surface_rms_m, true};
  return peer_side(q);
}

double axis_information(const Quality& lead, const Quality& confirmation) {
  if (confirmation.information.isZero() || lead.information.isZero()) return lead.min_eigenvalue;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
  es.computeDirect(confirmation.information);
  const Eigen::Vector3d axis = es.eigenvectors().col(0);
  return std::max(lead.min_eigenvalue, axis.dot(lead.information * axis));
}

namespace {

RuleResult strong_lead_limits(double eigenvalue, double eigenvalue_limit, const SideFit& side, const VerifyConfig& c) {
  const struct { Rule rule; double value, limit; } limits[] = {
      {Rule::strong_lead_eigenvalue, eigenvalue, eigenvalue_limit},
      {Rule::strong_lead_inlier_ratio, side.inlier_ratio, c.confirm_lead_inlier_ratio},
      {Rule::strong_lead, fit_score(side.inlier_ratio, side.rmse_m, c.max_rmse_m), c.confirm_lead_fit_score},
  };
  RuleResult r;
  r.applied = true;
  for (const auto& l : limits) {
    r.rule = l.rule;
    r.value = l.value;
    r.limit = l.limit;
    r.passed = l.value >= l.limit;
    if (!r.passed) break;
  }
  return r;
}

}  // namespace

RuleResult strong_lead_rule(const Hypothesis& lead, const VerifyConfig& c) {
  const Quality& q = lead.quality;
  return strong_lead_limits(q.min_eigenvalue, c.confirm_lead_eigenvalue, peer_side(q), c);
}

RuleResult strong_lead_rule(const Hypothesis& lead, const Hypothesis& confirmation, const VerifyConfig& c) {
  const Quality& q = lead.quality;
  const SideFit side = c.confirm_lead_sparse_side ? sparse_side(q) : peer_side(q);
  // A lead conditioned only on its wide spheres (Waiver::wide_conditioned) holds the axis
  // there, and is read there: its wide min_eigenvalue (a bound on its information along any
  // axis) against the wide limit. Its 10 m sphere lies in the same straight stretch as the
  // confirmation, with the axis free in both.
  if (lead.verdict[Check::min_eigenvalue].waiver == Waiver::wide_conditioned)
    return strong_lead_limits(lead.context.min_eigenvalue, kContextMinEigenvalue, side, c);
  const double eigenvalue = c.confirm_lead_axis ? axis_information(q, confirmation.quality) : q.min_eigenvalue;
  return strong_lead_limits(eigenvalue, c.confirm_lead_eigenvalue, side, c);
}

bool strong_lead(const Hypothesis& lead, const VerifyConfig& c) { return strong_lead_rule(lead, c).passed; }

bool confirmation_reads_own_side(const Quality& q, const VerifyConfig& c) {
  // A tunnel confirmation leans on its lead for its axis (Waiver::strong_lead): it is judged
  // on the peer's figures, so that no confirmation passes on two leniencies at once.
  return c.confirm_sparse_side && q.min_eigenvalue >= c.min_eigenvalue;
}

bool confirmation_reads_own_surface(const Quality& q, const VerifyConfig& c) {
  return confirmation_reads_own_side(q, c) && sparse_side(q).own_side && q.min_eigenvalue > kSlideEigenvalue &&
         q.reverse_inlier_ratio >= c.confirm_sparse_surface_inlier_ratio;
}

void judge_confirmation(Hypothesis& h, const Hypothesis& lead, const VerifyConfig& c) {
  const Quality& q = h.quality;
  SideFit side = confirmation_reads_own_side(q, c) ? sparse_side(q) : peer_side(q);
  if (confirmation_reads_own_surface(q, c) && q.reverse_surface_points > 0) {
    side.surface_rms_m = q.reverse_surface_rms_m;
    side.own_side_surface = true;
  }
  h.verdict = verdict_of(q, c, side);
  CheckResult& eig = h.verdict.checks[static_cast<size_t>(Check::min_eigenvalue)];
  if (!eig.passed && strong_lead_rule(lead, h, c).passed) eig.waiver = Waiver::strong_lead;
}

double fit_score(double common_inlier_ratio, double rmse_m, double max_rmse_m) {
  return common_inlier_ratio - rmse_m / (2.0 * std::max(max_rmse_m, 1e-6));
}

bool better(const Hypothesis& a, const Hypothesis& b, const VerifyConfig& c) {
  if (a.passes() != b.passes()) return a.passes();
  return fit_score(a.quality.common_inlier_ratio, a.quality.rmse_m, c.max_rmse_m) >
         fit_score(b.quality.common_inlier_ratio, b.quality.rmse_m, c.max_rmse_m);
}

bool agree(const Pose& a, const Pose& b, const Eigen::Vector3d& at, const VerifyConfig& c) {
  return (a * at - b * at).norm() <= c.agree_translation_m && rotation_error_deg(a, b) <= c.agree_rotation_deg;
}

bool agree_bent(const Pose& a, const Eigen::Vector3d& at_a, const Pose& b, const Eigen::Vector3d& at_b,
                const VerifyConfig& c) {
  const double d = (at_a - at_b).norm();
  const double t = c.agree_translation_m + std::min(c.bend_m_per_m * d, c.max_bend_m);
  const double r = c.agree_rotation_deg + std::min(c.bend_deg_per_m * d, c.max_bend_deg);
  return (a * at_a - b * at_a).norm() <= t && (a * at_b - b * at_b).norm() <= t && rotation_error_deg(a, b) <= r;
}

RuleResult look_alike_gate(double look_alike_q, const VerifyConfig& c, Rule rule) {
  RuleResult r;
  r.rule = rule;
  r.value = look_alike_q;
  r.limit = c.confirm_min_look_alike_q;
  r.applied = true;
  r.passed = look_alike_q >= r.limit;
  return r;
}

namespace {

bool independent(const Hypothesis& a, const Hypothesis& b, const VerifyConfig& c, Independence rule) {
  const double peer = (a.peer_position - b.peer_position).norm();
  if (rule == Independence::peer_map) return peer > c.look_alike_independent_m;
  return peer > c.independent_m || (a.own_position - b.own_position).norm() > c.independent_m;
}

bool wide_conditioned(const Hypothesis& h) {
  return h.verdict[Check::min_eigenvalue].waiver == Waiver::wide_conditioned;
}

// Hypotheses of a group that are mutually independent (greedy, best first): agreement
// between two candidates that cut the same two spheres is no second opinion.
// own_conditioning: a fit conditioned only by its wide spheres (Waiver::wide_conditioned)
// counts only first (as the lead): its position along the axis comes from the 25 m around
// it, which holds the other members' 10 m spheres and what conditions them (a lattice's
// junction fixed the stretch beside it onto the junction's look-alike), so it repeats their
// evidence. Rivals are counted without it, so that no rival looks weaker than it is.
std::vector<bool> independent_members(const std::vector<const Hypothesis*>& group, const VerifyConfig& c,
                                      Independence rule, bool own_conditioning = false) {
  std::vector<const Hypothesis*> kept;
  std::vector<bool> out;
  for (const Hypothesis* h : group) {
    const bool ind =
        (kept.empty() || !own_conditioning || !wide_conditioned(*h)) &&
        std::all_of(kept.begin(), kept.end(), [&](const Hypothesis* k) { return independent(*h, *k, c, rule); });
    if (ind) kept.push_back(h);
    out.push_back(ind);
  }
  return out;
}

int count(const std::vector<bool>& v) { return static_cast<int>(std::count(v.begin(), v.end(), true)); }

// A group's lead: its best hypothesis that is a candidate (a confirmation only backs one).
const Hypothesis* lead_of(const std::vector<const Hypothesis*>& group) {
  const auto it = std::find_if(group.begin(), group.end(), [](const Hypothesis* h) { return !h->confirmation; });
  return it == group.end() ? nullptr : *it;
}

// A group's conditioning: the strongest min_eigenvalue of its candidates (a confirmation's
// is checked against its lead, and may be waived). No candidate: 0.
double best_conditioning(const std::vector<const Hypothesis*>& group) {
  double best = 0.0;
  for (const Hypothesis* h : group)
    if (!h->confirmation) best = std::max(best, h->quality.min_eigenvalue);
  return best;
}

}  // namespace

bool explains_worse(const ContextFit& rival, const ContextFit& lead) {
  return rival.common_inlier_ratio < lead.common_inlier_ratio && rival.surface_rms_m > lead.surface_rms_m;
}

ContextStatus context_status(const Hypothesis& h, const VerifyConfig& c) {
  const ContextFit& x = h.context;
  if (!x.fitted) return ContextStatus::not_fitted;
  const bool held = agree(x.T_own_peer, h.T_own_peer, h.peer_position, c);
  return held && x.min_eigenvalue >= kContextMinEigenvalue ? ContextStatus::passed : ContextStatus::failed;
}

namespace {

bool gate_failed(const RuleResult& r) { return r.applied && !r.passed; }

}  // namespace

Independence independence_for(const Hypothesis& lead, const VerifyConfig& c) {
  const bool own = gate_failed(lead.look_alike);
  // An own map with no keyframe more than r from the lead's (a gate value of infinity) is
  // too small to show whether the place repeats: the peer's map then tells alone.
  const bool own_silent = lead.look_alike.applied && !std::isfinite(lead.look_alike.value);
  const bool both = (own || own_silent) && c.peer_look_alike_independence && gate_failed(lead.peer_look_alike);
  return (c.look_alike_independence && own) || both ? Independence::peer_map : Independence::either_map;
}

bool place_repeats(const Hypothesis& h, const VerifyConfig& c) {
  const bool own_silent = h.look_alike.applied && !std::isfinite(h.look_alike.value);
  const bool peer_reads = c.peer_look_alike || (c.peer_look_alike_silent_own && own_silent);
  return gate_failed(h.look_alike) || (peer_reads && gate_failed(h.peer_look_alike));
}

Decision decide(const std::vector<Hypothesis>& hypotheses, const VerifyConfig& c) {
  Decision d;
  d.hypotheses = static_cast<int>(hypotheses.size());
  auto index_of = [&](const Hypothesis* h) { return static_cast<int>(h - hypotheses.data()); };
  std::vector<const Hypothesis*> passing;
  for (const auto& h : hypotheses)
    if (h.passes()) passing.push_back(&h);
  if (passing.empty()) {
    d.outcome = hypotheses.empty() ? Outcome::no_hypotheses : Outcome::none_passed;
    const auto closest = std::min_element(hypotheses.begin(), hypotheses.end(), [&](const Hypothesis& a, const Hypothesis& b) {
      if (a.verdict.failures() != b.verdict.failures()) return a.verdict.failures() < b.verdict.failures();
      return better(a, b, c);
    });
    if (closest != hypotheses.end()) d.closest = index_of(&*closest), d.verdict = closest->verdict;
    return d;
  }
  std::stable_sort(passing.begin(), passing.end(), [&](const Hypothesis* a, const Hypothesis* b) { return better(*a, *b, c); });

  // Greedy clustering by agreement, best hypothesis first: each group is one transform.
  std::vector<std::vector<const Hypothesis*>> groups;
  for (const Hypothesis* h : passing) {
    auto g = std::find_if(groups.begin(), groups.end(), [&](const auto& grp) {
      const Hypothesis& g = *grp.front();
      return agree_bent(g.T_own_peer, g.peer_position, h->T_own_peer, h->peer_position, c);
    });
    if (g == groups.end()) groups.push_back({h});
    else g->push_back(h);
  }
  // Each group counted as its lead's independence says; a rival is counted the loose way
  // (either map), so that a stricter count never makes a rival look weaker than it is.
  std::vector<std::vector<bool>> members(groups.size());
  std::vector<int> evidence(groups.size());
  std::vector<Independence> rule(groups.size(), Independence::either_map);
  for (size_t i = 0; i < groups.size(); ++i) {
    if (const Hypothesis* l = lead_of(groups[i])) rule[i] = independence_for(*l, c);
    members[i] = independent_members(groups[i], c, rule[i], true);
    evidence[i] = count(members[i]);
  }
  // The dominance rule, before the strongest group is chosen: a group far less conditioned
  // than the best-conditioned one is neither lead nor rival.
  std::vector<double> conditioning(groups.size());
  for (size_t i = 0; i < groups.size(); ++i) conditioning[i] = best_conditioning(groups[i]);
  const double best_conditioned = *std::max_element(conditioning.begin(), conditioning.end());
  std::vector<bool> dominated(groups.size());
  for (size_t i = 0; i < groups.size(); ++i) {
    dominated[i] = lead_of(groups[i]) && conditioning[i] <= kSlideEigenvalue &&
                   kRivalDominanceFactor * conditioning[i] < best_conditioned;
    if (dominated[i]) evidence[i] = 0;
  }
  // The context rule between any two groups, before the strongest is chosen: a group whose
  // lead's surroundings hold it (context check passed, its place with no look-alike) refutes
  // another group whose lead's wide fit they condition kContextFactor times better and which
  // its surroundings explain worse: such a group is no lead and no rival (Decision::refuted).
  // A tunnel's slides can outnumber the one right fit of a straight stretch, and only the
  // 25 m around them tells them apart; the strongest group is chosen from what is left.
  const auto held = [&](const Hypothesis* l) {
    return l && !place_repeats(*l, c) && context_status(*l, c) == ContextStatus::passed;
  };
  // by (held) refutes l where l's wide fit went onto by's transform (its surroundings carried
  // it there: no second place), or where they condition l far less and explain it worse.
  const auto refutes = [&](const Hypothesis* by, const Hypothesis* l) {
    if (!l || !l->context.fitted) return false;
    if (agree(l->context.T_own_peer, by->T_own_peer, l->peer_position, c)) return true;
    return by->context.min_eigenvalue > kContextFactor * l->context.min_eigenvalue && explains_worse(l->context, by->context);
  };
  // The fit that stands for a group on the wide spheres: its lead, or a confirmation
  // group's best (a confirmation converged away from its lead has a T12 of its own). It is
  // compared wherever its wide fit converged: one that its surroundings pulled onto another
  // well-conditioned place is not refuted, one they pulled onto a held lead's transform is.
  const auto stand_in = [&](size_t i) { return lead_of(groups[i]) ? lead_of(groups[i]) : groups[i].front(); };
  std::vector<bool> refuted_by_held(groups.size());
  std::vector<const Hypothesis*> held_leads;
  for (size_t j = 0; j < groups.size(); ++j)
    if (c.context && !dominated[j] && held(lead_of(groups[j]))) held_leads.push_back(lead_of(groups[j]));
  for (size_t i = 0; i < groups.size(); ++i) {
    const Hypothesis* l = stand_in(i);
    refuted_by_held[i] = !dominated[i] && std::any_of(held_leads.begin(), held_leads.end(), [&](const Hypothesis* by) {
      return by != l && refutes(by, l);
    });
    if (refuted_by_held[i]) evidence[i] = 0;
  }
  const size_t top = static_cast<size_t>(std::max_element(evidence.begin(), evidence.end()) - evidence.begin());
  // The context rule as the decision reports it (Decision::context_rule): the strongest
  // group's lead, where its surroundings hold it, against the strongest rival left. A lead
  // whose own context check failed refutes nothing; nor does one whose place the own map
  // repeats (its look-alike gate fails: a lattice of alike junctions), whose surroundings
  // repeat as well.
  const Hypothesis* top_lead = lead_of(groups[top]);
  const bool top_gated = top_lead && place_repeats(*top_lead, c);
  const ContextStatus top_context =
      c.context && top_lead && !top_gated ? context_status(*top_lead, c) : ContextStatus::not_fitted;
  const double top_wide = top_context == ContextStatus::passed ? top_lead->context.min_eigenvalue : 0.0;
  double rival_wide = 0.0;  // the strongest unrefuted rival's
  double rival_conditioning = 0.0;
  std::vector<int> unrefuted;  // leads of the rival groups still counted
  // A fit conditioned only by its wide spheres does not contest a lead that its own 10 m
  // sphere conditions better than a slide: it stands on borrowed evidence (its own sphere
  // leaves the axis free), and without the waiver it would not pass at all. The
  // confirmations fitted for such a fit stand on it, and contest no more than it does. A
  // lead conditioned no better than a slide, or itself waived, is contested by them in full.
  const bool top_own_conditioned = top_lead && !wide_conditioned(*top_lead) &&
                                   top_lead->quality.min_eigenvalue > kSlideEigenvalue;
  const auto on_borrowed_conditioning = [&](const Hypothesis* h) {
    if (!h->confirmation) return wide_conditioned(*h);
    return std::any_of(hypotheses.begin(), hypotheses.end(), [&](const Hypothesis& g) {
      return !g.confirmation && g.candidate == h->candidate && wide_conditioned(g);
    });
  };
  const auto contests = [&](const Hypothesis* h) { return !top_own_conditioned || !on_borrowed_conditioning(h); };
  for (size_t i = 0; i < groups.size(); ++i) {
    if (i == top) continue;
    if (std::none_of(groups[i].begin(), groups[i].end(), contests)) {
      ++d.discounted;
      continue;
    }
    // A group of confirmations alone, or one better conditioned than a slide, is never
    // discounted: no conditioning of the winner would do.
    rival_conditioning = std::max(rival_conditioning, lead_of(groups[i]) && conditioning[i] <= kSlideEigenvalue
                                                          ? conditioning[i] : HUGE_VAL);
    if (dominated[i]) {
      ++d.discounted;
      continue;
    }
    if (refuted_by_held[i]) {  // refuted by the surroundings of another group's lead (the top's among them)
      ++d.refuted;
      continue;
    }
    const Hypothesis* l = stand_in(i);
    rival_wide = std::max(rival_wide, l->context.fitted ? l->context.min_eigenvalue : HUGE_VAL);
    std::vector<const Hypothesis*> contesting;
    std::copy_if(groups[i].begin(), groups[i].end(), std::back_inserter(contesting), contests);
    d.rivals = std::max(d.rivals, count(independent_members(contesting, c, Independence::either_map)));
    unrefuted.push_back(index_of(l));
  }
  if (groups.size() > 1) {
    d.dominance_rule.applied = true;
    d.dominance_rule.strict = true;
    d.dominance_rule.value = conditioning[top];
    d.dominance_rule.limit = kRivalDominanceFactor * rival_conditioning;
    d.dominance_rule.passed = d.discounted == static_cast<int>(groups.size()) - 1;
  }
  const int contenders = static_cast<int>(groups.size()) - 1 - d.discounted;  // rivals before the context rule
  if (contenders > 0 && top_context != ContextStatus::not_fitted) {
    d.context_rule.applied = true;
    d.context_rule.strict = true;
    d.context_rule.value = top_wide;
    d.context_rule.limit = kContextFactor * rival_wide;
    d.context_rule.passed = d.refuted == contenders;
  }
  // The context fits the merge loop may still make (after the lead's look-alike gate, when
  // not applied yet): none once the strongest lead's own context check or its gate failed.
  if (c.context && top_lead && !top_gated && !unrefuted.empty() && top_context != ContextStatus::failed) {
    d.contested.push_back(index_of(top_lead));
    d.contested.insert(d.contested.end(), unrefuted.begin(), unrefuted.end());
  } else if (top_lead && !top_lead->context.asked &&
             std::any_of(held_leads.begin(), held_leads.end(), [&](const Hypothesis* by) { return by != top_lead; })) {
    // A disagreeing fit that its surroundings hold, even one that does not contest the lead
    // (on borrowed conditioning): the lead's own surroundings are asked whether they refute it.
    d.contested.push_back(index_of(top_lead));
  }
  d.independence = rule[top];
  d.groups = static_cast<int>(groups.size());

  // The transform published is a candidate's: a confirmation only backs one. The lead
  // comes first in the supporters.
  const auto lead = std::find_if(groups[top].begin(), groups[top].end(), [](const Hypothesis* h) { return !h->confirmation; });
  if (lead != groups[top].end()) d.supporters.push_back({index_of(*lead), (*lead)->candidate, false, (*lead)->own_keyframe,
                                                         (*lead)->peer_keyframe, members[top][lead - groups[top].begin()], (*lead)->verdict});
  for (size_t k = 0; k < groups[top].size(); ++k) {
    const Hypothesis* h = groups[top][k];
    if (lead != groups[top].end() && h == *lead) continue;
    d.supporters.push_back({index_of(h), h->candidate, h->confirmation, h->own_keyframe, h->peer_keyframe, members[top][k], h->verdict});
  }
  if (lead == groups[top].end()) {
    d.outcome = Outcome::only_confirmations;
    d.verdict = groups[top].front()->verdict;
    return d;
  }
  d.best = index_of(*lead);
  d.verdict = (*lead)->verdict;
  d.bend.surface_m = (*lead)->quality.surface_bend_m;
  for (const Hypothesis* h : groups[top]) {
    const Eigen::Vector3d& at = h->peer_position;
    const double t = ((*lead)->T_own_peer * at - h->T_own_peer * at).norm();
    if (t > d.bend.translation_m) d.bend.translation_m = t, d.bend.over_m = (at - (*lead)->peer_position).norm();
    d.bend.rotation_deg = std::max(d.bend.rotation_deg, rotation_error_deg((*lead)->T_own_peer, h->T_own_peer));
  }
  d.look_alike = (*lead)->look_alike;
  d.peer_look_alike = (*lead)->peer_look_alike;
  // The rule is recorded against a confirmation it waived, if any (each is judged on its own axis).
  auto tunnel = [&](bool waived) {
    return std::find_if(hypotheses.begin(), hypotheses.end(), [&, waived](const Hypothesis& h) {
      const CheckResult& eig = h.verdict[Check::min_eigenvalue];
      return h.confirmation && h.candidate == (*lead)->candidate && !eig.passed &&
             (!waived || eig.waiver == Waiver::strong_lead);
    });
  };
  auto tunnel_confirmation = tunnel(true);
  if (tunnel_confirmation == hypotheses.end()) tunnel_confirmation = tunnel(false);
  if (tunnel_confirmation != hypotheses.end()) d.strong_lead = strong_lead_rule(**lead, *tunnel_confirmation, c);
  d.support = evidence[top] - 1;

  d.rival_rule.applied = true;
  d.rival_rule.strict = true;
  d.rival_rule.value = evidence[top];
  d.rival_rule.limit = kRivalEvidenceFactor * d.rivals;
  d.rival_rule.passed = d.rivals == 0 || evidence[top] > kRivalEvidenceFactor * d.rivals;
  d.support_rule.applied = true;
  d.support_rule.value = evidence[top];
  d.support_rule.limit = 1 + c.min_support;
  d.support_rule.passed = evidence[top] >= 1 + c.min_support;
  if (!d.rival_rule.passed) d.outcome = Outcome::ambiguous;
  else if (!d.support_rule.passed) d.outcome = Outcome::unconfirmed;
  else d.outcome = Outcome::accepted, d.accepted = d.best;
  return d;
}

bool settled(const Decision& d, const VerifyConfig& c) {
  return d.merged() && d.rivals == 0 && d.support >= c.settle_support;
}

bool wants_confirmation(const Decision& d, const VerifyConfig& c) {
  return d.best >= 0 && d.rivals == 0 && !settled(d, c);
}

const char* to_string(Check c) {
  switch (c) {
    case Check::rmse: return "rmse_m";
    case Check::common_inlier_ratio: return "common_inlier_ratio";
    case Check::surface_rms: return "surface_rms_m";
    case Check::path_collisions: return "path_collisions";
    case Check::min_eigenvalue: return "min_eigenvalue";
  }
  return "?";
}

const char* to_string(ContextStatus s) {
  switch (s) {
    case ContextStatus::not_fitted: return "not_fitted";
    case ContextStatus::passed: return "passed";
    case ContextStatus::failed: return "failed";
  }
  return "?";
}

const char* to_string(Independence i) { return i == Independence::peer_map ? "peer_map" : "either_map"; }

const char* to_string(Bound b) { return b == Bound::at_most ? "at_most" : "at_least"; }

const char* to_string(Waiver w) {
  switch (w) {
    case Waiver::none: return "none";
    case Waiver::strong_lead: return "strong_lead";
    case Waiver::wide_conditioned: return "wide_conditioned";
    case Waiver::blurred_surface: return "blurred_surface";
  }
  return "?";
}

const char* to_string(Rule r) {
  switch (r) {
    case Rule::support: return "support";
    case Rule::rivals: return "rivals";
    case Rule::dominance: return "dominance";
    case Rule::look_alike: return "look_alike";
    case Rule::peer_look_alike: return "peer_look_alike";
    case Rule::strong_lead_eigenvalue: return "strong_lead_eigenvalue";
    case Rule::strong_lead_inlier_ratio: return "strong_lead_inlier_ratio";
    case Rule::strong_lead: return "strong_lead";
    case Rule::context: return "context";
  }
  return "?";
}

const char* to_string(Outcome o) {
  switch (o) {
    case Outcome::accepted: return "accepted";
    case Outcome::no_keyframes: return "no_keyframes";
    case Outcome::no_hypotheses: return "no_hypotheses";
    case Outcome::none_passed: return "none_passed";
    case Outcome::only_confirmations: return "only_confirmations";
    case Outcome::ambiguous: return "ambiguous";
    case Outcome::unconfirmed: return "unconfirmed";
  }
  return "?";
}

std::string describe(const Decision& d) {
  std::ostringstream s;
  s << to_string(d.outcome);
  switch (d.outcome) {
    case Outcome::accepted:
      s << ": " << d.support << " independent hypothesis(es) agree";
      if (d.rivals > 0) s << ", " << d.rivals << " disagreeing outvoted";
      if (d.discounted > 0) s << ", " << d.discounted << " disagreeing group(s) far less conditioned not counted";
      if (d.refuted > 0) s << ", " << d.refuted << " disagreeing group(s) refuted by their wider surroundings";
      s << "; the maps bend " << d.bend.translation_m << " m / " << d.bend.rotation_deg << " deg over "
        << d.bend.over_m << " m from one rigid transform";
      break;
    case Outcome::ambiguous:
      s << ": " << d.groups << " disagreeing transforms pass (" << d.rival_rule.value << " vs " << d.rivals
        << " independent hypotheses, more than " << kRivalEvidenceFactor << "x needed)";
      if (d.context_rule.applied)
        s << "; context: " << d.refuted << " of " << d.groups - 1 - d.discounted << " rival group(s) refuted, the lead's wide "
          << "min_eigenvalue " << d.context_rule.value << " (more than " << d.context_rule.limit << " needed)";
      break;
    case Outcome::unconfirmed:
      s << ": " << d.support << " independent hypothesis(es) agree, " << d.support_rule.limit - 1 << " needed";
      if (d.refuted > 0) s << " (" << d.refuted << " disagreeing group(s) refuted by their wider surroundings)";
      if (d.strong_lead.applied && !d.strong_lead.passed)
        s << " (a tunnel confirmation does not count: the lead is not strong; " << to_string(d.strong_lead.rule) << " "
          << d.strong_lead.value << ", at least " << d.strong_lead.limit << " needed)";
      break;
    case Outcome::none_passed: {
      s << ": " << d.hypotheses << " fit(s), the closest failed";
      for (const CheckResult& r : d.verdict.checks)
        if (!r.ok()) s << " " << to_string(r.check) << " " << r.value << (r.bound == Bound::at_most ? " > " : " < ") << r.limit;
      break;
    }
    default: break;
  }
  return s.str();
}

}  // namespace frame
