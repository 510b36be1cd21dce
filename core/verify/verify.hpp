// Verification decides: a wrong transform published as a merge is the worst failure.
#pragma once

#include "core/registration/gicp.hpp"

#include <string>
#include <vector>

namespace frame {

struct VerifyConfig {
  int max_refined = 5;              // candidates refined with GICP
  double max_rmse_m = 0.25;
  double min_inlier_ratio = 0.45;   // over the common volume of the two spheres
  double inlier_m = 0.3;            // a peer point with an own point this close is an inlier
  double min_eigenvalue = 0.02;     // per inlier: a straight tunnel leaves its axis free
  double agree_translation_m = 0.5; // two candidates agree when their T12 differ less
  double agree_rotation_deg = 2.0;
  double independent_m = 8.0;       // candidates farther apart than this are independent
};

struct Quality {
  double fitness = 0.0;
  double rmse_m = 0.0;
  double inlier_ratio = 0.0;
  double min_eigenvalue = 0.0;
};

struct Hypothesis {
  int candidate = -1;               // index into the candidate list
  Pose T_own_peer = Pose::Identity();
  Eigen::Vector3d own_position = Eigen::Vector3d::Zero();  // where in the own map it was found
  Quality quality;
  bool passes = false;              // thresholds alone
  std::string failed;               // the first threshold it failed
};

Quality quality_of(const GicpResult& r);
// Applies the thresholds to one hypothesis (sets passes / failed).
void check_thresholds(Hypothesis& h, const VerifyConfig& config);
bool agree(const Pose& a, const Pose& b, const VerifyConfig& config);

struct Decision {
  int accepted = -1;                // index into `hypotheses`, -1 = no overlap
  int support = 0;                  // independent hypotheses that agree with it
  std::string reason;
};

// Picks the hypothesis to publish, or none: it must pass the thresholds, and when another
// passing hypothesis from an independent place exists, they must agree.
Decision decide(const std::vector<Hypothesis>& hypotheses, const VerifyConfig& config);

}  // namespace frame
