// The merge-quality scoreboard (bench/scoreboard.hpp): one command for every group of
// issue 13, printing per group recall, wrong merges, and the median and p90 of the errors.
//
//   OMP_WAIT_POLICY=passive nice build/bench/bench_scoreboard [--cases 20] [--seed 20261215]
//       [--groups balm-same,balm-own16,balm-peer16,balm-far,balm-both16,drift-0.5%,drift-1%,gallery,
//                 sweep-mine,sweep-grid,sweep-corridors] [--quiet] [--diagnose] [--only "S1|S2"] [--config FILE]
//
// Every case is drawn from one seed (printed), so a run is reproducible; the simulator
// seeds are not the tests'. Not a Google Benchmark: it measures quality, not time.
#include "bench/data_dir.hpp"
#include "bench/scoreboard.hpp"
#include "config/config.hpp"
#include "core/common/memory_policy.hpp"

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <set>
#include <sstream>

using namespace frame;
using namespace frame::scoreboard;

namespace {

int usage() {
  std::cerr << "usage: bench_scoreboard [--cases N] [--seed S] [--groups g1,g2,...] [--quiet] [--diagnose] [--only 'S1|S2'] [--look-alike-independence] [--config FILE]\n"
               "groups: balm-same balm-own16 balm-peer16 balm-far balm-both16 drift-0.5% drift-1% gallery sweep-mine "
               "sweep-grid sweep-corridors\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  frame::retain_freed_memory();  // as frame and framed: the merge timings are theirs
  int cases = 20;
  MergeConfig config;
  uint64_t seed = 20261215;
  bool verbose = true;
  std::set<std::string> groups = {"balm-same", "balm-own16", "balm-peer16", "balm-far", "balm-both16", "drift-0.5%", "drift-1%",
                                  "gallery", "sweep-mine", "sweep-grid", "sweep-corridors"};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--cases" && i + 1 < argc) cases = std::atoi(argv[++i]);
    else if (a == "--seed" && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--quiet") verbose = false;
    else if (a == "--only" && i + 1 < argc) {  // cases whose label contains one of these ('|': labels hold commas)
      std::stringstream ss(argv[++i]);
      for (std::string l; std::getline(ss, l, '|');) only().push_back(l);
    } else if (a == "--diagnose") diagnose() = true;  // every fit of a case not merged right
    else if (a == "--look-alike-independence") config.verify.look_alike_independence = true;  // opt-in rule, to measure it
    else if (a == "--config" && i + 1 < argc) config = load_merge_config(argv[++i]);  // a variant to measure, as `frame merge --config`
    else if (a == "--groups" && i + 1 < argc) {
      groups.clear();
      std::stringstream ss(argv[++i]);
      for (std::string g; std::getline(ss, g, ',');) groups.insert(g);
    } else return usage();
  }
  if (cases < 1) return usage();
  std::printf("scoreboard: seed %llu, %d cases a group\n", static_cast<unsigned long long>(seed), cases);
  const auto backend = make_descriptor_backend({});
  std::vector<GroupResult> results;
  const auto t0 = std::chrono::steady_clock::now();
  auto done = [&](GroupResult g) {
    if (verbose) print_header(), print_group(g);
    if (diagnose()) print_diagnosis(g);
    results.push_back(std::move(g));
  };

  const std::vector<BalmKind> kinds = {BalmKind::Same, BalmKind::Own16, BalmKind::Peer16, BalmKind::Far, BalmKind::Both16};
  if (std::any_of(kinds.begin(), kinds.end(), [&](BalmKind k) { return groups.count(balm_name(k)); })) {
    const std::string dir = bench::data_dir() + "/balm";
    if (!std::filesystem::exists(dir + "/poses.txt")) {
      std::printf("balm groups skipped: no data at %s (see ../shared/data/README.md)\n", dir.c_str());
    } else {
      const BalmData balm = load_balm(dir, *backend);
      for (size_t i = 0; i < kinds.size(); ++i)
        if (groups.count(balm_name(kinds[i])))
          done(run_balm_group(balm, kinds[i], cases, seed + i, *backend, config, verbose));
    }
  }

  // Simulator seeds: from the scoreboard seed, far from the tests' (5-21).
  auto sim_seeds = [&](uint64_t group, int n) {
    std::vector<uint64_t> s;
    for (int i = 0; i < n; ++i) s.push_back(1000 + (seed % 1000) * 100 + group * 10000 + i);
    return s;
  };
  if (groups.count("drift-0.5%"))
    done(run_sim_pairs("drift-0.5%", pair_config(0.005, sim::PathMode::Overlap, 120), sim_seeds(1, cases), 0.20, 1.0,
                       *backend, config, verbose));
  if (groups.count("drift-1%"))
    done(run_sim_pairs("drift-1%", pair_config(0.01, sim::PathMode::Overlap, 120), sim_seeds(2, cases), 0.20, 1.0, *backend,
                       config, verbose));
  if (groups.count("gallery"))
    done(run_sim_pairs("gallery", pair_config(0.0, sim::PathMode::Gallery, 120), sim_seeds(3, cases), 0.10, 0.5, *backend,
                       config, verbose));

  // The sweeps: a few runs each (a run is many prefix pairs), 0.10 m / 0.5 deg as the
  // simulator tests judge.
  const int runs = std::max(1, cases / 10);
  if (groups.count("sweep-mine")) {
    GroupResult g{"sweep-mine", 0.10, 0.5, {}};
    for (uint64_t s : sim_seeds(4, runs))
      sweep_prefixes(g, sim::simulate(sweep_config(s, sim::WorldType::Mine, 3, 120)), {20, 40, 60, 80, 120}, *backend,
                     config, verbose, "seed " + std::to_string(s));
    done(g);
  }
  if (groups.count("sweep-grid")) {
    GroupResult g{"sweep-grid", 0.10, 0.5, {}};
    for (uint64_t s : sim_seeds(5, runs))
      sweep_prefixes(g, sim::simulate(sweep_config(s, sim::WorldType::Corridors, 3, 120)), {20, 60, 100}, *backend,
                     config, verbose, "seed " + std::to_string(s));
    done(g);
  }
  if (groups.count("sweep-corridors")) {
    // Two robots, whole runs both ways (as tests/test_merge_sim's SelfSimilarCorridors).
    GroupResult g{"sweep-corridors", 0.10, 0.5, {}};
    for (uint64_t s : sim_seeds(6, std::max(1, cases / 2))) {
      sim::SimConfig c = sweep_config(s, sim::WorldType::Corridors, 2, 120);
      c.sensors = {"vlp16", "os1-64"};
      sweep_prefixes(g, sim::simulate(c), {120}, *backend, config, verbose, "seed " + std::to_string(s));
    }
    done(g);
  }

  std::printf("\nscoreboard: seed %llu, %d cases a group, %.0f s\n", static_cast<unsigned long long>(seed), cases,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  print_header();
  int wrong = 0;
  for (const GroupResult& g : results) print_group(g), wrong += g.wrong();
  if (diagnose())
    for (const GroupResult& g : results) print_diagnosis(g);
  return wrong == 0 ? 0 : 1;
}
