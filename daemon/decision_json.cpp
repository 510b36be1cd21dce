#include "daemon/decision_json.hpp"

#include <cmath>

namespace frame::daemon {

namespace {

nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json checks_json(const Verdict& v) {
  nlohmann::json out = nlohmann::json::array();
  for (const CheckResult& c : v.checks)
    out.push_back({{"check", to_string(c.check)}, {"value", number(c.value)}, {"limit", number(c.limit)},
                   {"bound", to_string(c.bound)}, {"passed", c.passed}, {"waiver", to_string(c.waiver)},
                   {"margin", number(c.margin())}});
  return out;
}

nlohmann::json rule_json(const RuleResult& r) {
  return {{"rule", to_string(r.rule)}, {"value", number(r.value)}, {"limit", number(r.limit)},
          {"strict", r.strict}, {"passed", r.passed}, {"margin", number(r.margin())}};
}

}  // namespace

nlohmann::json decision_json(const Decision& d) {
  nlohmann::json j;
  j["outcome"] = to_string(d.outcome);
  j["summary"] = describe(d);
  j["support"] = d.support;
  j["rivals"] = d.rivals;
  j["discounted"] = d.discounted;
  j["refuted"] = d.refuted;
  j["groups"] = d.groups;
  j["hypotheses"] = d.hypotheses;
  j["lead"] = nullptr;
  if (!d.supporters.empty() && !d.supporters.front().confirmation) {
    const Supporter& s = d.supporters.front();
    j["lead"] = {{"hypothesis", s.hypothesis}, {"candidate", s.candidate}, {"own_keyframe", s.own_keyframe},
                 {"peer_keyframe", s.peer_keyframe}};
  }
  const bool judged = d.best >= 0 || d.closest >= 0 || d.outcome == Outcome::only_confirmations;
  j["checks"] = judged ? checks_json(d.verdict) : nlohmann::json::array();
  j["supporters"] = nlohmann::json::array();
  for (const Supporter& s : d.supporters) {
    nlohmann::json waived = nlohmann::json::array();
    for (const CheckResult& c : s.verdict.checks)
      if (c.waiver != Waiver::none) waived.push_back(to_string(c.check));
    j["supporters"].push_back({{"hypothesis", s.hypothesis}, {"candidate", s.candidate},
                               {"confirmation", s.confirmation}, {"own_keyframe", s.own_keyframe},
                               {"peer_keyframe", s.peer_keyframe}, {"independent", s.independent},
                               {"waived", waived}});
  }
  j["bend"] = nullptr;
  if (d.best >= 0)
    j["bend"] = {{"translation_m", number(d.bend.translation_m)}, {"rotation_deg", number(d.bend.rotation_deg)},
                 {"over_m", number(d.bend.over_m)}, {"surface_m", number(d.bend.surface_m)}};
  j["independence"] = to_string(d.independence);
  j["rules"] = nlohmann::json::array();
  for (const RuleResult* r : {&d.rival_rule, &d.dominance_rule, &d.context_rule, &d.support_rule, &d.look_alike, &d.peer_look_alike,
                               &d.strong_lead})
    if (r->applied) j["rules"].push_back(rule_json(*r));
  return j;
}

}  // namespace frame::daemon
