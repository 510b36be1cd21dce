// Recall in the simulator's prefix sweeps (issue 13, section 4), the scoreboard's sweep
// groups on seeds of their own: every ordered robot pair and own/peer prefix of a run is
// merged; a pair truly overlaps when some peer keyframe's sphere shares at least half its
// volume with an own keyframe's (exact positions). Recall is asserted as a figure against
// that count (right: tests/test_merge_sim's 0.10 m / 0.5 deg), and no published merge may be
// wrong (beyond the scoreboard's 1 m / 2 deg), so a sweep that merges nothing fails as surely
// as one that merges wrong. Where the engine does not reach the recall yet, the test
// holds the recall it reaches today (a floor) and prints the target it misses.
#include "bench/scoreboard.hpp"
#include "test_util.hpp"

namespace frame {
namespace {

using namespace scoreboard;

// floor: the recall this engine must keep (a regression bound); target: issue 13's.
void expect_sweep(const GroupResult& g, double floor, double target) {
  print_header();
  print_group(g);
  print_diagnosis(g);
  for (const CaseResult& c : g.cases)
    EXPECT_FALSE(c.wrong) << g.name << " " << c.label << " is a wrong merge: T_e " << c.te << " m, R_e " << c.re
                          << " deg (" << c.reason << ")";
  ASSERT_GT(g.overlapping(), 0) << "no prefix pair overlaps: nothing tested";
  EXPECT_GE(g.recall(), floor) << g.name << ": " << g.right() << " of " << g.overlapping()
                               << " truly overlapping prefix pairs merged";
  if (g.recall() < target)
    std::printf("%s: recall %.0f %% is below issue 13's target %.0f %% (open)\n", g.name.c_str(), 100 * g.recall(),
                100 * target);
}

// The mine's run of identical cross-cuts, three robots with different LiDARs.
TEST(ScoreboardSweeps, MineRecallAtLeast80Percent) {
  const auto backend = make_descriptor_backend({});
  GroupResult g{"sweep-mine", 0.10, 0.5, {}};
  sweep_prefixes(g, sim::simulate(sweep_config(3101, sim::WorldType::Mine, 3, 120)), {20, 40, 60, 80, 120}, *backend,
                 {}, false, "seed 3101");
  expect_sweep(g, 0.80, 0.80);
}

// The corridor grid: junctions alike every way and every period. No prefix pair merges
// right today (0 of 12 on this seed; issue 13 asks 50 %): the test holds "never wrong" and
// the overlap count, and prints the recall.
TEST(ScoreboardSweeps, CorridorGridNeverWrongRecallOpen) {
  const auto backend = make_descriptor_backend({});
  GroupResult g{"sweep-grid", 0.10, 0.5, {}};
  sweep_prefixes(g, sim::simulate(sweep_config(3201, sim::WorldType::Corridors, 3, 120)), {20, 60, 100}, *backend, {},
                 false, "seed 3201");
  expect_sweep(g, 0.0, 0.50);
}

// Long, smooth, self-similar corridors (tests/test_merge_sim's SelfSimilarCorridors): two
// robots, the whole runs merged both ways, on seeds of its own. It held "never wrong" only;
// now it counts the truly overlapping pairs and asserts recall against them too: 3 of 12
// today (25 %), held as a floor less one case (2 of 12); issue 13's 50 % is printed.
TEST(ScoreboardSweeps, SelfSimilarCorridorsRecall) {
  const auto backend = make_descriptor_backend({});
  GroupResult g{"sweep-corridors", 0.10, 0.5, {}};
  for (uint64_t seed : {3301, 3302, 3303, 3304, 3305, 3306}) {
    sim::SimConfig c = sweep_config(seed, sim::WorldType::Corridors, 2, 120);
    c.sensors = {"vlp16", "os1-64"};
    sweep_prefixes(g, sim::simulate(c), {120}, *backend, {}, false, "seed " + std::to_string(seed));
  }
  expect_sweep(g, 2.0 / 12.0 - 1e-9, 0.50);
}

}  // namespace
}  // namespace frame
