// Place retrieval, measured on its own (no registration): for the scoreboard's groups
// (bench/scoreboard.hpp, same splits and seeds), how often the candidates that the merge
// would refine (core/candidates) hold a pair of keyframes of the same place, and how often a
// peer keyframe's nearest own q belong to its place.
//
//   OMP_WAIT_POLICY=passive nice build/bench/bench_retrieval [--cases 20] [--seed 20261215]
//       [--groups balm-same,balm-own16,balm-peer16,balm-far,gallery,drift-0.5%] [--verbose]
//
// Per group:
//   cases_found   cases whose candidates (max_candidates, spread) hold a right place pair
//                 (the truth puts their keyframes within kPlaceM = 5 m): the scoreboard's
//                 "place" column, without the fits;
//   rank          median over the cases of the rank of the first right pair among all
//                 peer-query pairs sorted by q distance (before spreading);
//   query@1/@3    over the peer keyframes with an own keyframe within 5 m, the rate at which
//                 the nearest (3 nearest) own q include one within 5 m;
//   d_right/d_med the median q distance of the nearest right pair over the median q distance
//                 of all pairs (a descriptor that tells places apart has it well below 1).
// Not a Google Benchmark: it measures quality, not time.
#include "bench/scoreboard.hpp"
#include "core/candidates/candidates.hpp"
#include "core/index/place_index.hpp"

#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <set>
#include <sstream>

using namespace frame;
using namespace frame::scoreboard;

namespace {

struct Side {
  std::vector<KeyframeDescriptor> kf;   // in the robot's own frame (only for spreading)
  std::vector<Eigen::Vector3d> world;   // true positions, one world frame for both sides
};

struct Tally {
  std::string name;
  int cases = 0, found = 0, queries = 0, hit1 = 0, hit3 = 0;
  std::vector<double> ranks, ratios;
  void print() const {
    auto med = [](std::vector<double> v) {
      if (v.empty()) return static_cast<double>(NAN);
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    std::printf("%-12s cases_found %2d/%2d  rank median %6.0f  query@1 %5.1f%% query@3 %5.1f%% (%4d)  d_right/d_med %.3f\n",
                name.c_str(), found, cases, med(ranks), queries ? 100.0 * hit1 / queries : 0.0,
                queries ? 100.0 * hit3 / queries : 0.0, queries, med(ratios));
    std::fflush(stdout);
  }
};

void score_case(Tally& t, const Side& own, const Side& peer, const CandidateConfig& cc, bool verbose,
                const std::string& label) {
  const PlaceIndex index(own.kf);
  // The gallery's robots never come within kPlaceM: there, a right pair is one within 2 m
  // of the nearest cross-robot pair (the gallery's end and the junction it looks into).
  double nearest = INFINITY;
  for (const auto& a : own.world)
    for (const auto& b : peer.world) nearest = std::min(nearest, (a - b).norm());
  const double place_m = std::max(kPlaceM, nearest + 2.0);
  auto right = [&](int o, int p) { return (own.world[o] - peer.world[p]).norm() <= place_m; };
  const std::vector<Candidate> cands = find_candidates(index, own.kf, peer.kf, cc);
  bool found = false;
  for (const Candidate& c : cands) found = found || right(c.own, c.peer);
  ++t.cases;
  t.found += found;
  // All pairs by q distance: rank of the first right one, and the distance ratio.
  std::vector<std::pair<float, bool>> all;
  for (size_t p = 0; p < peer.kf.size(); ++p)
    for (size_t o = 0; o < own.kf.size(); ++o) {
      float d = 0;
      for (size_t i = 0; i < own.kf[o].d.q.size(); ++i) d += std::pow(own.kf[o].d.q[i] - peer.kf[p].d.q[i], 2.0f);
      all.emplace_back(std::sqrt(d), right(static_cast<int>(o), static_cast<int>(p)));
    }
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  double rank = NAN, d_right = NAN;
  for (size_t i = 0; i < all.size(); ++i)
    if (all[i].second) {
      rank = static_cast<double>(i);
      d_right = all[i].first;
      break;
    }
  if (!std::isnan(rank)) t.ranks.push_back(rank), t.ratios.push_back(d_right / all[all.size() / 2].first);
  for (size_t p = 0; p < peer.kf.size(); ++p) {
    bool reachable = false;
    for (size_t o = 0; o < own.kf.size(); ++o) reachable = reachable || right(static_cast<int>(o), static_cast<int>(p));
    if (!reachable) continue;
    ++t.queries;
    const auto nn = index.knn(peer.kf[p].d.q, 3);
    for (size_t r = 0; r < nn.size(); ++r)
      if (right(nn[r].index, static_cast<int>(p))) {
        t.hit1 += r == 0;
        ++t.hit3;
        break;
      }
  }
  if (verbose)
    std::printf("  %s %s: %s, first right pair (<= %.1f m) at rank %.0f of %zu (d %.3f, median %.3f)\n", t.name.c_str(),
                label.c_str(), found ? "found" : "NOT FOUND", place_m, rank, all.size(), d_right, all[all.size() / 2].first);
}

Side balm_side(const BalmData& b, const std::vector<size_t>& ids, bool thin) {
  Side s;
  for (size_t k : ids) {
    s.kf.push_back({static_cast<int>(k), b.poses[k], thin ? b.d16[k] : b.d64[k]});
    s.world.push_back(b.poses[k].translation());
  }
  return s;
}

Side sim_side(const sim::SimOutput& s, size_t r, const DescriptorBackend& backend) {
  const sim::SimRobot& robot = s.robots[r];
  Side side;
  side.kf.resize(robot.poses.size());
  const SensorInfo sensor = robot.lidar.sensor_info();
#pragma omp parallel for schedule(dynamic)
  for (size_t k = 0; k < robot.poses.size(); ++k)
    side.kf[k] = {static_cast<int>(k), robot.poses[k], backend.compute(robot.scans[k].points, robot.poses[k], sensor)};
  for (size_t k = 0; k < robot.poses.size(); ++k) side.world.push_back(robot.T_world_sensor(k).translation());
  return side;
}

std::string data_dir() {
  if (const char* env = std::getenv("FRAME_DATA_DIR")) return env;
  return FRAME_DATA_DIR;
}

}  // namespace

int main(int argc, char** argv) {
  int cases = 20;
  uint64_t seed = 20261215;
  bool verbose = false;
  std::set<std::string> groups = {"balm-same", "balm-own16", "balm-peer16", "balm-far", "gallery", "drift-0.5%"};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--cases" && i + 1 < argc) cases = std::atoi(argv[++i]);
    else if (a == "--seed" && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--verbose") verbose = true;
    else if (a == "--groups" && i + 1 < argc) {
      groups.clear();
      std::stringstream ss(argv[++i]);
      for (std::string g; std::getline(ss, g, ',');) groups.insert(g);
    } else {
      std::cerr << "usage: bench_retrieval [--cases N] [--seed S] [--groups g1,...] [--verbose]\n";
      return 2;
    }
  }
  std::printf("retrieval: seed %llu, %d cases a group\n", static_cast<unsigned long long>(seed), cases);
  const auto backend = make_descriptor_backend({});
  CandidateConfig cc;
  if (const char* v = std::getenv("NPQ")) cc.neighbors_per_query = std::atoi(v);
  const std::vector<BalmKind> kinds = {BalmKind::Same, BalmKind::Own16, BalmKind::Peer16, BalmKind::Far};
  if (std::any_of(kinds.begin(), kinds.end(), [&](BalmKind k) { return groups.count(balm_name(k)); })) {
    const std::string dir = data_dir() + "/balm";
    if (!std::filesystem::exists(dir + "/poses.txt")) {
      std::printf("balm groups skipped: no data at %s\n", dir.c_str());
    } else {
      const BalmData balm = load_balm(dir, *backend);
      for (size_t i = 0; i < kinds.size(); ++i) {
        if (!groups.count(balm_name(kinds[i]))) continue;
        Tally t;
        t.name = balm_name(kinds[i]);
        std::mt19937_64 rng(seed + i);  // bench_scoreboard's draw: the same splits
        for (int c = 0; c < cases; ++c) {
          const BalmSplit s = random_balm_split(balm, kinds[i], rng);
          score_case(t, balm_side(balm, s.own, s.own16), balm_side(balm, s.peer, s.peer16), cc, verbose, s.label);
        }
        t.print();
      }
    }
  }
  auto sim_group = [&](const std::string& name, const sim::SimConfig& base, const std::vector<uint64_t>& seeds) {
    Tally t;
    t.name = name;
    for (uint64_t sd : seeds) {
      sim::SimConfig c = base;
      c.seed = sd;
      const sim::SimOutput s = sim::simulate(c);
      score_case(t, sim_side(s, 0, *backend), sim_side(s, 1, *backend), cc, verbose, "seed " + std::to_string(sd));
    }
    t.print();
  };
  // bench_scoreboard's simulator seeds.
  auto sim_seeds = [&](uint64_t group, int n) {
    std::vector<uint64_t> v;
    for (int k = 0; k < n; ++k) v.push_back(1000 + (seed % 1000) * 100 + group * 10000 + static_cast<uint64_t>(k));
    return v;
  };
  if (groups.count("gallery")) sim_group("gallery", pair_config(0.0, sim::PathMode::Gallery, 120), sim_seeds(3, cases));
  if (groups.count("drift-0.5%")) sim_group("drift-0.5%", pair_config(0.005, sim::PathMode::Overlap, 120), sim_seeds(1, cases));
  return 0;
}
