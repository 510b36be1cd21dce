// Recall in the simulator's prefix sweeps (issue 13, section 4), the scoreboard's sweep
// groups on seeds of their own: every ordered robot pair and own/peer prefix of a run is
// merged; a pair truly overlaps when some peer keyframe's sphere shares at least half its
// volume with an own keyframe's (exact positions). Recall is asserted as a figure against
// that count, and every published merge must be right (tests/test_merge_sim's 0.10 m /
// 0.5 deg), so a sweep that merges nothing fails as surely as one that merges wrong.
#include "bench/scoreboard.hpp"
#include "test_util.hpp"

namespace frame {
namespace {

using namespace scoreboard;

void expect_sweep(const GroupResult& g, double target) {
  print_header();
  print_group(g);
  for (const CaseResult& c : g.cases)
    if (c.status == MergeStatus::Merged)
      EXPECT_TRUE(c.right) << g.name << " " << c.label << " is a wrong merge: T_e " << c.te << " m, R_e " << c.re
                           << " deg (" << c.reason << ")";
  ASSERT_GT(g.overlapping(), 0) << "no prefix pair overlaps: nothing tested";
  EXPECT_GE(g.recall(), target) << g.name << ": " << g.right() << " of " << g.overlapping()
                                << " truly overlapping prefix pairs merged";
}

// The mine's run of identical cross-cuts, three robots with different LiDARs.
TEST(ScoreboardSweeps, MineRecallAtLeast80Percent) {
  const auto backend = make_descriptor_backend({});
  GroupResult g{"sweep-mine", 0.10, 0.5, {}};
  sweep_prefixes(g, sim::simulate(sweep_config(3101, sim::WorldType::Mine, 3, 120)), {20, 40, 60, 80, 120}, *backend,
                 {}, false, "seed 3101");
  expect_sweep(g, 0.80);
}

// The corridor grid: junctions alike every way and every period.
TEST(ScoreboardSweeps, CorridorGridRecallAtLeast50Percent) {
  const auto backend = make_descriptor_backend({});
  GroupResult g{"sweep-grid", 0.10, 0.5, {}};
  sweep_prefixes(g, sim::simulate(sweep_config(3201, sim::WorldType::Corridors, 3, 120)), {20, 60, 100}, *backend, {},
                 false, "seed 3201");
  expect_sweep(g, 0.50);
}

}  // namespace
}  // namespace frame
