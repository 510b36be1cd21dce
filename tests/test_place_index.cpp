// The place index: exact below IndexSearchPolicy::exact_up_to (what every merge of a few
// thousand keyframes gets), bounded above it, with its recall against brute force held.
#include "core/index/index_refresh.hpp"
#include "core/index/place_index.hpp"
#include "test_util.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

namespace frame {
namespace {

// q of a place: a smooth function of the position along a walk (as real q are), normalised.
std::vector<KeyframeDescriptor> walk(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::mt19937_64 world(99);
  std::vector<Eigen::Vector3f> waves(64);
  for (auto& w : waves) w = Eigen::Vector3f(0.05f * g(world), 0.05f * g(world), 3.0f * g(world));
  std::vector<KeyframeDescriptor> out(n);
  double x = 0, y = 0, heading = 0;
  for (size_t k = 0; k < n; ++k) {
    heading += 0.3 * g(rng);
    x += 2.0 * std::cos(heading), y += 2.0 * std::sin(heading);
    Eigen::VectorXf q(64);
    for (int d = 0; d < 64; ++d)
      q[d] = std::pow(0.8f, static_cast<float>(d)) * std::sin(waves[d].x() * x + waves[d].y() * y + waves[d].z()) + 0.01f * g(rng);
    q.normalize();
    out[k].keyframe = static_cast<int>(k);
    out[k].d.q.assign(q.data(), q.data() + 64);
  }
  return out;
}

size_t overlap(const std::vector<Neighbor>& a, const std::vector<Neighbor>& b) {
  size_t n = 0;
  for (const auto& x : a)
    for (const auto& y : b) n += x.index == y.index;
  return n;
}

// How far a neighbour's distance from the search and from brute force may differ: the same
// distance of unit-norm q, computed two ways in float.
constexpr float kDistanceTolerance = 1e-5f;

// Whether index.knn(q, k) is the brute-force answer for every q of `queries`: min(k, the
// index's size) neighbours, the same rows in the same order at the same distances. On failure
// it says the first query and rank that differ.
testing::AssertionResult knn_is_brute_force(const PlaceIndex& index, const std::vector<KeyframeDescriptor>& queries,
                                            int k) {
  const size_t want = std::min(static_cast<size_t>(k), index.size());
  for (size_t j = 0; j < queries.size(); ++j) {
    const auto got = index.knn(queries[j].d.q, k), truth = index.knn_brute_force(queries[j].d.q, k);
    if (got.size() != want || truth.size() != want)
      return testing::AssertionFailure() << "query " << j << ": " << got.size() << " neighbours, brute force "
                                         << truth.size() << ", " << want << " wanted";
    for (size_t i = 0; i < want; ++i)
      if (got[i].index != truth[i].index || !(std::abs(got[i].distance - truth[i].distance) <= kDistanceTolerance))
        return testing::AssertionFailure() << "query " << j << ", rank " << i << ": row " << got[i].index << " at "
                                           << got[i].distance << ", brute force row " << truth[i].index << " at "
                                           << truth[i].distance;
  }
  return testing::AssertionSuccess();
}

TEST(PlaceIndex, ExactBelowTheThresholdEqualsBruteForce) {
  const auto own = walk(3000, 1), peer = walk(200, 2);
  const PlaceIndex index(own);
  ASSERT_TRUE(index.exact());
  EXPECT_TRUE(knn_is_brute_force(index, peer, 5));
}

// Above the threshold: the bounded search returns sorted, distinct neighbours with their
// true distances, finds at least 95 % of the exact k nearest (bench_scale: 0.99 and more on
// its maps), and with an unbounded budget it is exact.
TEST(PlaceIndex, BoundedSearchKeepsRecallAndIsExactWithoutABudget) {
  const auto own = walk(30000, 3), peer = walk(300, 4);
  IndexSearchPolicy bounded;
  bounded.exact_up_to = 1000;
  IndexSearchPolicy unbounded = bounded;
  unbounded.examined_budget = SIZE_MAX;
  const PlaceIndex a(own, bounded), b(own, unbounded);
  ASSERT_FALSE(a.exact());
  size_t found = 0, wanted = 0;
  for (const auto& kf : peer) {
    const auto truth = a.knn_brute_force(kf.d.q, 3);
    const auto got = a.knn(kf.d.q, 3);
    ASSERT_EQ(got.size(), 3u);
    for (size_t i = 0; i < got.size(); ++i) {
      if (i > 0) {
        EXPECT_LE(got[i - 1].distance, got[i].distance);
      }
      const Eigen::Map<const Eigen::VectorXf> x(own[got[i].index].d.q.data(), 64), y(kf.d.q.data(), 64);
      EXPECT_NEAR(got[i].distance, (x - y).norm(), 1e-4f);
    }
    EXPECT_EQ(overlap(got, got), got.size()) << "a neighbour listed twice";
    found += overlap(got, truth), wanted += truth.size();
    const auto all = b.knn(kf.d.q, 3);
    for (size_t i = 0; i < all.size(); ++i) EXPECT_EQ(all[i].index, truth[i].index);
  }
  EXPECT_GE(static_cast<double>(found) / static_cast<double>(wanted), 0.95);
}

// Above the threshold, over a map of another shape than the walk (q spread over 64 axes
// alike, so the 16-axis tree prunes little and the row codes' rounding is what is left):
// the bounded search with an unbounded budget is still the brute-force answer, distances
// included: a row's code rules it out only when its rounding cannot bring it nearer.
TEST(PlaceIndex, BoundedSearchIsExactWithoutABudgetOnIsotropicQ) {
  std::mt19937_64 rng(11);
  std::normal_distribution<float> g(0.0f, 1.0f);
  auto random_q = [&](size_t n) {
    std::vector<KeyframeDescriptor> out(n);
    for (auto& kf : out) {
      Eigen::VectorXf q(64);
      for (int d = 0; d < 64; ++d) q[d] = g(rng);
      q.normalize();
      kf.d.q.assign(q.data(), q.data() + 64);
    }
    return out;
  };
  const auto own = random_q(6000), peer = random_q(100);
  IndexSearchPolicy unbounded;
  unbounded.exact_up_to = 1000;
  unbounded.examined_budget = SIZE_MAX;
  const PlaceIndex b(own, unbounded);
  ASSERT_FALSE(b.exact());
  EXPECT_TRUE(knn_is_brute_force(b, peer, 5));
}

// The bounded search's tree is implicit (node i's children 2i and 2i + 1, every split in
// halves), so its shape depends on the map's size: over sizes that fill the tree's last
// level to every degree (one row a leaf past a power of two, a partial last level, maps
// smaller than a leaf), the search with an unbounded budget is the brute-force answer.
TEST(PlaceIndex, BoundedSearchIsExactWithoutABudgetAtEverySize) {
  const auto peer = walk(40, 8);
  for (const size_t n : {1u, 5u, 16u, 17u, 33u, 255u, 257u, 1000u, 4097u}) {
    const auto own = walk(n, 7);
    IndexSearchPolicy unbounded;
    unbounded.exact_up_to = 0;
    unbounded.examined_budget = SIZE_MAX;
    const PlaceIndex index(own, unbounded);
    ASSERT_FALSE(index.exact());
    EXPECT_TRUE(knn_is_brute_force(index, peer, 5)) << n << " keyframes";
  }
}

// What a bounded search reports doing (bench_scale's counters): a budget stops it within
// one leaf past the budget; without one every search ends by the tree's bound, its answer
// complete within the rows it examined; and the rows ranked in float are some of those.
TEST(PlaceIndex, BoundedSearchCountsItsWork) {
  const auto own = walk(30000, 3), peer = walk(100, 4);
  IndexSearchPolicy bounded;
  bounded.exact_up_to = 1000;
  bounded.examined_budget = 128;
  IndexSearchPolicy unbounded = bounded;
  unbounded.examined_budget = SIZE_MAX;
  const PlaceIndex a(own, bounded), b(own, unbounded);
  SearchCounts ca, cb;
  for (const auto& kf : peer) {
    const size_t before = ca.examined;
    a.knn(kf.d.q, 3, &ca);
    EXPECT_LT(ca.examined - before, bounded.examined_budget + bounded.leaf_size);
    b.knn(kf.d.q, 3, &cb);
  }
  EXPECT_EQ(ca.searches, peer.size());
  EXPECT_EQ(cb.searches, peer.size());
  EXPECT_EQ(cb.exact_ends, peer.size()) << "an unbounded search ends by the tree's bound";
  EXPECT_LT(ca.exact_ends, peer.size()) << "the walk's searches need more than 128 rows";
  EXPECT_GT(cb.examined, ca.examined);
  EXPECT_LE(cb.completed, cb.examined);
  EXPECT_LE(cb.floats, cb.examined);
  EXPECT_GE(cb.leaves, peer.size());
  EXPECT_LE(cb.examined, cb.leaves * unbounded.leaf_size);
}

// From large_from keyframes a search's leaves and budget are the large map's: leaves of up
// to large_leaf_size rows (30000 rows split to leaves of ~29), searches stopped within one
// leaf past large_examined_budget; a map below large_from keeps leaf_size and
// examined_budget.
TEST(PlaceIndex, LargeMapsUseTheirLeavesAndBudget) {
  const auto own = walk(30000, 3), peer = walk(100, 4);
  IndexSearchPolicy small;
  small.exact_up_to = 1000;
  small.examined_budget = 128;
  small.large_from = own.size() + 1;
  small.large_leaf_size = 32;
  small.large_examined_budget = 256;
  IndexSearchPolicy large = small;
  large.large_from = own.size();
  const PlaceIndex a(own, small), b(own, large);
  SearchCounts ca, cb;
  size_t most_a = 0, most_b = 0;
  for (const auto& kf : peer) {
    const size_t before_a = ca.examined, before_b = cb.examined;
    a.knn(kf.d.q, 3, &ca);
    b.knn(kf.d.q, 3, &cb);
    most_a = std::max(most_a, ca.examined - before_a), most_b = std::max(most_b, cb.examined - before_b);
  }
  EXPECT_LT(most_a, small.examined_budget + small.leaf_size);
  EXPECT_LT(most_b, large.large_examined_budget + large.large_leaf_size);
  EXPECT_GT(most_b, small.examined_budget + small.leaf_size) << "the walk's searches need more than 128 rows";
  EXPECT_LE(ca.examined, ca.leaves * small.leaf_size);
  EXPECT_LE(cb.examined, cb.leaves * large.large_leaf_size);
  EXPECT_GT(cb.examined, cb.leaves * small.leaf_size) << "leaves of more than leaf_size rows";
  large.large_leaf_size = 0;
  try {
    const PlaceIndex bad(own, large);
    ADD_FAILURE() << "large_leaf_size 0 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("large_leaf_size"), std::string::npos) << e.what();
  }
}

// A growing map's index: rebuilt every min_period_s while a build is cheap, and no more
// often than its build time over max_core_share once it is not; never for an unchanged map.
TEST(IndexRefresh, RebuildsTakeAtMostTheirShareOfACore) {
  IndexRefreshPolicy policy;
  policy.min_period_s = 0.2;
  policy.max_core_share = 0.02;
  IndexRefresh r(policy);
  EXPECT_FALSE(r.due(0.0, 0)) << "nothing to index";
  EXPECT_TRUE(r.due(0.0, 10)) << "no index yet";
  r.built(0.0, 10, 0.001);
  EXPECT_FALSE(r.due(5.0, 10)) << "the map did not change";
  EXPECT_FALSE(r.due(0.1, 11)) << "within min_period_s";
  EXPECT_TRUE(r.due(0.2, 11)) << "a 1 ms build: every min_period_s";
  r.built(0.2, 100000, 0.172);  // a 100k-keyframe build (bench_scale)
  EXPECT_FALSE(r.due(0.4, 100001));
  EXPECT_FALSE(r.due(0.2 + 0.172 / 0.02 - 0.01, 100010)) << "8.6 s between 172 ms builds: 2 % of a core";
  EXPECT_TRUE(r.due(0.2 + 0.172 / 0.02 + 0.01, 100010));
  EXPECT_EQ(r.builds(), 2u);
  EXPECT_NEAR(r.total_build_s(), 0.173, 1e-9);
  EXPECT_EQ(r.keyframes(), 100000u);
}

TEST(PlaceIndex, BadInputIsRefused) {
  auto own = walk(10, 5);
  own[3].d.q.pop_back();
  EXPECT_THROW(PlaceIndex{own}, std::invalid_argument);
  const PlaceIndex index(walk(10, 5));
  EXPECT_THROW(index.knn(std::vector<float>(3, 0.0f), 1), std::invalid_argument);
  EXPECT_TRUE(index.knn(walk(1, 6)[0].d.q, 0).empty());
  EXPECT_EQ(index.knn(walk(1, 6)[0].d.q, 50).size(), 10u);  // k beyond the map: the whole map
  IndexSearchPolicy bad;
  bad.leaf_size = 0;
  EXPECT_THROW(PlaceIndex(walk(10, 5), bad), std::invalid_argument);
}

}  // namespace
}  // namespace frame
