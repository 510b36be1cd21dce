// The decision as a user reads it (frame merge, results.json): every check and rule with
// value, limit and margin, the supporters with confirmations and waivers marked.
#include "daemon/decision_json.hpp"

#include <gtest/gtest.h>

#include <limits>

namespace frame {
namespace {

Hypothesis fit(int id, double x_m, double inliers, double eig) {
  Hypothesis h;
  h.candidate = id;
  h.own_keyframe = 10 + id;
  h.peer_keyframe = 20 + id;
  h.own_position = Eigen::Vector3d(x_m, 0, 0);
  h.peer_position = Eigen::Vector3d(0, x_m, 0);
  h.quality.rmse_m = 0.05;
  h.quality.common_inlier_ratio = inliers;
  h.quality.min_eigenvalue = eig;
  return h;
}

TEST(DecisionJson, AcceptedShowsLeadChecksSupportersAndRules) {
  const VerifyConfig c;
  Hypothesis lead = fit(0, 0, 0.99, 7.0);
  judge(lead, c);
  lead.look_alike = look_alike_gate(std::numeric_limits<double>::infinity(), c);
  Hypothesis along = fit(0, 10, 0.97, 0.55);
  along.confirmation = true;
  judge_confirmation(along, lead, c);
  const Decision d = decide({lead, along}, c);
  ASSERT_EQ(d.outcome, Outcome::accepted);
  const nlohmann::json j = daemon::decision_json(d);
  EXPECT_EQ(j["outcome"], "accepted");
  EXPECT_EQ(j["lead"]["own_keyframe"], 10);
  ASSERT_EQ(j["checks"].size(), kCheckCount);
  for (const auto& k : j["checks"]) {
    EXPECT_TRUE(k["passed"].get<bool>()) << k.dump();
    EXPECT_GE(k["margin"].get<double>(), 0.0) << k.dump();
  }
  EXPECT_EQ(j["checks"][4]["check"], "min_eigenvalue");
  EXPECT_DOUBLE_EQ(j["checks"][4]["limit"].get<double>(), c.min_eigenvalue);
  ASSERT_EQ(j["supporters"].size(), 2u);
  EXPECT_FALSE(j["supporters"][0]["confirmation"].get<bool>());
  EXPECT_TRUE(j["supporters"][1]["confirmation"].get<bool>());
  EXPECT_EQ(j["supporters"][1]["waived"], nlohmann::json::array({"min_eigenvalue"}));
  ASSERT_EQ(j["rules"].size(), 4u);
  EXPECT_EQ(j["rules"][0]["rule"], "rivals");
  EXPECT_EQ(j["rules"][1]["rule"], "support");
  EXPECT_TRUE(j["rules"][1]["passed"].get<bool>());
  EXPECT_EQ(j["rules"][2]["rule"], "look_alike");
  EXPECT_TRUE(j["rules"][2]["value"].is_null()) << "no look-alike at all: infinity is written as null";
  EXPECT_EQ(j["rules"][3]["rule"], "strong_lead") << "the waiver's reason: the lead was strong enough";
  EXPECT_TRUE(j["rules"][3]["passed"].get<bool>());
  EXPECT_DOUBLE_EQ(j["rules"][3]["limit"].get<double>(), c.confirm_lead_fit_score);
  EXPECT_EQ(nlohmann::json::parse(j.dump()), j) << "what is written reads back the same";
}

TEST(DecisionJson, DiscountedRivalShowsTheDominanceRule) {
  const VerifyConfig c;
  std::vector<Hypothesis> hs = {fit(0, 0, 0.99, 8.0), fit(1, 30, 0.95, 6.0), fit(2, 60, 0.97, 1.2)};
  hs[2].T_own_peer.translation().x() = 7.0;  // slid 7 m along the tunnel
  for (Hypothesis& h : hs) judge(h, c);
  const nlohmann::json j = daemon::decision_json(decide(hs, c));
  EXPECT_EQ(j["outcome"], "accepted") << j.dump();
  EXPECT_EQ(j["rivals"], 0);
  EXPECT_EQ(j["discounted"], 1);
  ASSERT_EQ(j["rules"].size(), 3u);
  EXPECT_EQ(j["rules"][1]["rule"], "dominance");
  EXPECT_DOUBLE_EQ(j["rules"][1]["value"].get<double>(), 8.0);
  EXPECT_DOUBLE_EQ(j["rules"][1]["limit"].get<double>(), kRivalDominanceFactor * 1.2);
  EXPECT_TRUE(j["rules"][1]["passed"].get<bool>());
  EXPECT_GT(j["rules"][1]["margin"].get<double>(), 0.0);
}

TEST(DecisionJson, RefusalSaysWhichCheckFailedAndByHowMuch) {
  const VerifyConfig c;
  Hypothesis h = fit(0, 0, 0.3, 0.5);
  judge(h, c);
  const nlohmann::json j = daemon::decision_json(decide({h}, c));
  EXPECT_EQ(j["outcome"], "none_passed");
  EXPECT_TRUE(j["lead"].is_null());
  int failed = 0;
  for (const auto& k : j["checks"])
    if (!k["passed"].get<bool>()) {
      ++failed;
      EXPECT_LT(k["margin"].get<double>(), 0.0);
    }
  EXPECT_EQ(failed, 2);  // common_inlier_ratio and min_eigenvalue
  EXPECT_TRUE(j["rules"].empty());
  const nlohmann::json none = daemon::decision_json(decide({}, c));
  EXPECT_EQ(none["outcome"], "no_hypotheses");
  EXPECT_TRUE(none["checks"].empty());
}

}  // namespace
}  // namespace frame
