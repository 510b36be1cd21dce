// How the merge's costs grow with the map: synthetic robots of 1k, 10k and 100k keyframes.
// Scans are not needed for these figures, so the keyframes are synthetic: poses along a
// long random walk (a keyframe every 2 m), q a smooth function of the place (see
// synthetic_robot), as a descriptor of a place is, and w of the real size (240 values). The maps hold no points, so every candidate stops at its
// empty sphere and merge_total is what does not depend on the spheres: the index, the
// queries, candidate selection.
// Counters: index_build_ms, query_us (one k = 3 query, mean of 1000), recall (against the
// brute-force k nearest), merge_total_ms (both robots N keyframes), descriptor_bytes (as
// frame merge counts them: id, pose, q, w), index_bytes (what the index holds),
// engine_keyframe_bytes (descriptors and poses of both robots), robots_rss_mb (what making
// them added to the resident set), and what the bounded searches did (leaves, examined,
// boxes, floats, completed, exact_ends: SearchCounts). BM_IndexCompletion: how far into the
// search order the exact answer lies. BM_RescoreRefresh: the daemon's own-index rebuilds
// while its map grows (rescore_builds, rescore_build_s, rescore_core_share).
#include "bench/bench_main.hpp"
#include "core/index/index_refresh.hpp"
#include "core/index/place_index.hpp"
#include "core/pipeline/offline.hpp"

#include <Eigen/QR>
#include <benchmark/benchmark.h>

#include <chrono>
#include <ctime>
#include <fstream>
#include <unistd.h>
#include <map>
#include <random>

namespace {

using namespace frame;

constexpr int kQ = 64, kW = 240;

// q of a place: 64 random planar waves of the position, of decaying amplitude (0.75^k: the
// variance shares 0.44, 0.25, 0.14, 0.08, ... of the first principal axes, as measured on
// the balm descriptors: 0.47, 0.22, 0.13, 0.05), turned by a random rotation (the variance
// of real q is not along the axes either), plus noise; normalised.
// with_w = false leaves w empty (what the index alone needs: 1M keyframes with w would
// take 2.5 GB for the two robots).
std::vector<KeyframeDescriptor> synthetic_robot(size_t n, uint64_t seed, uint64_t world_seed, bool with_w = true) {
  // The same world (waves, rotation) for every robot; each robot its own walk.
  std::mt19937_64 world(world_seed);
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<Eigen::Vector3f> waves(kQ);  // kx, ky, phase
  for (auto& w : waves) w = Eigen::Vector3f(0.05f * g(world), 0.05f * g(world), 3.0f * g(world));
  Eigen::MatrixXf random(kQ, kQ);
  for (int i = 0; i < kQ * kQ; ++i) random.data()[i] = g(world);
  const Eigen::MatrixXf rotation = Eigen::HouseholderQR<Eigen::MatrixXf>(random).householderQ();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> turn(-0.3, 0.3);
  std::vector<KeyframeDescriptor> out(n);
  double x = 0, y = 0, heading = 0;
  Eigen::VectorXf f(kQ);
  for (size_t k = 0; k < n; ++k) {
    heading += turn(rng);
    x += 2.0 * std::cos(heading), y += 2.0 * std::sin(heading);
    KeyframeDescriptor& kf = out[k];
    kf.keyframe = static_cast<int>(k);
    kf.T_map_sensor = Pose::Identity();
    kf.T_map_sensor.translation() = Eigen::Vector3d(x, y, 0.0);
    kf.T_map_sensor.linear() = Rz(heading);
    for (int d = 0; d < kQ; ++d) {
      const Eigen::Vector3f& w = waves[d];
      f[d] = std::pow(0.75f, static_cast<float>(d)) *
                 std::sin(w.x() * static_cast<float>(x) + w.y() * static_cast<float>(y) + w.z()) +
             0.01f * g(rng);
    }
    const Eigen::VectorXf q = (rotation * f).normalized();
    kf.d.q.assign(q.data(), q.data() + kQ);
    if (with_w) kf.d.w.resize(kW);
    for (int i = 0; i < kW; ++i) {
      const float v = g(rng);  // drawn either way: keyframe k has the same q with or without w
      if (with_w) kf.d.w[static_cast<size_t>(i)] = v;
    }
  }
  return out;
}

// CPU time of this thread: on a loaded machine the wall time of a query is mostly waiting
// for a core, which says nothing about how the query grows with the map.
double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

double resident_mb();

struct Robots {
  RobotMap own, peer;
  double resident_mb = 0;  // what making the two robots added to the process
};

const Robots& robots(size_t n, bool with_w = true) {
  static std::map<std::pair<size_t, bool>, Robots> cache;
  auto it = cache.find({n, with_w});
  if (it == cache.end()) {
    Robots r;
    const double before = resident_mb();
    r.own.keyframes = synthetic_robot(n, 1, 7, with_w);
    r.peer.keyframes = synthetic_robot(n, 2, 7, with_w);
    r.resident_mb = resident_mb() - before;
    it = cache.emplace(std::make_pair(n, with_w), std::move(r)).first;
  }
  return it->second;
}

// Bytes the process holds now (resident set), from /proc/self/statm.
double resident_mb() {
  std::ifstream statm("/proc/self/statm");
  size_t pages = 0, resident = 0;
  statm >> pages >> resident;
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

// Bytes one robot's side holds for its keyframes: the descriptors and poses (its map is
// the voxel map, one cell a voxel, which grows with the area mapped, not checked here).
size_t keyframe_bytes(const std::vector<KeyframeDescriptor>& kfs) {
  size_t b = 0;
  for (const auto& k : kfs) b += sizeof(KeyframeDescriptor) + sizeof(float) * (k.d.q.capacity() + k.d.w.capacity());
  return b;
}

// The place index alone: build over N own q, then 1000 queries (k = neighbors_per_query).
// Second argument: 0 = the exact search at every size (the baseline), 1 = the default
// policy (exact up to IndexSearchPolicy::exact_up_to keyframes, bounded above), 2 = the
// default without its large-map leaves and budget (leaf_size and examined_budget at every
// size: what policy 1 is measured against at 1M). recall is
// the share of the exact k nearest (by brute force) that the query returned. Maps of 1M
// keyframes are made without w (the index does not read it); process_rss_mb is the
// resident set after the index was built.
constexpr size_t kWithoutW = 1000000;
void BM_IndexScale(benchmark::State& state) {
  const size_t n = static_cast<size_t>(state.range(0));
  const Robots& r = robots(n, n < kWithoutW);
  const MergeConfig config;
  IndexSearchPolicy policy;
  if (state.range(1) == 0) policy.exact_up_to = SIZE_MAX;
  if (state.range(1) == 2) policy.large_from = SIZE_MAX;
  const int k = config.candidates.neighbors_per_query;
  double build = 0, query = 0, query_cpu = 0;
  size_t memory = 0;
  constexpr int kQueries = 1000;
  for (auto _ : state) {
    std::mt19937_64 rng(3);
    auto t0 = std::chrono::steady_clock::now();
    const PlaceIndex index(r.own.keyframes, policy);
    build += ms_since(t0);
    memory = index.memory_bytes();
    t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_ms();
    for (int i = 0; i < kQueries; ++i) benchmark::DoNotOptimize(index.knn(r.peer.keyframes[rng() % n].d.q, k));
    query_cpu += (thread_cpu_ms() - c0) * 1000.0 / kQueries;
    query += ms_since(t0) * 1000.0 / kQueries;
  }
  // Recall, outside the timing: the same queries against the brute-force k nearest.
  const PlaceIndex index(r.own.keyframes, policy);
  std::mt19937_64 rng(3);
  size_t found = 0, wanted = 0;
  SearchCounts counts;
  for (int i = 0; i < kQueries; ++i) {
    const auto& q = r.peer.keyframes[rng() % n].d.q;
    const auto got = index.knn(q, k, &counts), truth = index.knn_brute_force(q, k);
    for (const Neighbor& t : truth) {
      ++wanted;
      for (const Neighbor& g : got) found += g.index == t.index;
    }
  }
  const double it = static_cast<double>(state.iterations());
  size_t desc = 0;
  for (const auto& kf : r.peer.keyframes) desc += 4 + 12 * 4 + 4 * (kf.d.q.size() + kW);
  state.counters["keyframes"] = static_cast<double>(n);
  state.counters["exact"] = index.exact();
  state.counters["index_build_ms"] = build / it;
  state.counters["query_us"] = query / it;
  state.counters["query_cpu_us"] = query_cpu / it;
  state.counters["recall"] = static_cast<double>(found) / static_cast<double>(wanted);
  if (counts.searches > 0) {
    const double s = static_cast<double>(counts.searches);
    state.counters["leaves"] = static_cast<double>(counts.leaves) / s;
    state.counters["boxes"] = static_cast<double>(counts.boxes) / s;
    state.counters["examined"] = static_cast<double>(counts.examined) / s;
    state.counters["floats"] = static_cast<double>(counts.floats) / s;
    state.counters["exact_ends"] = static_cast<double>(counts.exact_ends) / s;
    state.counters["completed"] = static_cast<double>(counts.completed) / s;
  }
  state.counters["descriptor_bytes"] = static_cast<double>(desc);
  state.counters["index_bytes"] = static_cast<double>(memory);
  state.counters["index_bytes_a_keyframe"] = static_cast<double>(memory) / static_cast<double>(n);
  state.counters["process_rss_mb"] = resident_mb();
}
BENCHMARK(BM_IndexScale)
    ->ArgsProduct({{1000, 10000, 100000}, {0, 1}})
    ->Args({static_cast<int64_t>(kWithoutW), 1})
    ->Args({static_cast<int64_t>(kWithoutW), 2})
    ->ArgNames({"keyframes", "policy"})
    ->Iterations(3)
    ->Unit(benchmark::kMillisecond);

// How far into the best-bin-first order a query's exact answer lies: the bounded search
// with no budget, and for each of the 1000 queries the rows it had examined when its k
// nearest last changed (quantiles complete_p50 ... complete_max), against the rows an
// exact search examines in all (examined: the rest proves the answer). A budget reaches a
// recall only if it covers these ranks; their growth with the map is the growth of any
// best-bin-first search that keeps its recall.
void BM_IndexCompletion(benchmark::State& state) {
  const size_t n = static_cast<size_t>(state.range(0));
  const Robots& r = robots(n, n < kWithoutW);
  IndexSearchPolicy policy;
  policy.exact_up_to = 0;
  policy.examined_budget = SIZE_MAX;
  policy.large_from = SIZE_MAX;  // leaves of leaf_size rows at every size: ranks comparable across sizes
  const int k = MergeConfig{}.candidates.neighbors_per_query;
  std::vector<double> complete;
  SearchCounts counts;
  for (auto _ : state) {
    const PlaceIndex index(r.own.keyframes, policy);
    std::mt19937_64 rng(3);
    complete.clear();
    counts = {};
    for (int i = 0; i < 1000; ++i) {
      const size_t before = counts.completed;
      benchmark::DoNotOptimize(index.knn(r.peer.keyframes[rng() % n].d.q, k, &counts));
      complete.push_back(static_cast<double>(counts.completed - before));
    }
  }
  std::sort(complete.begin(), complete.end());
  const auto at = [&](double p) { return complete[std::min(complete.size() - 1, static_cast<size_t>(p * static_cast<double>(complete.size())))]; };
  state.counters["keyframes"] = static_cast<double>(n);
  state.counters["complete_p50"] = at(0.5);
  state.counters["complete_p90"] = at(0.9);
  state.counters["complete_p99"] = at(0.99);
  state.counters["complete_p999"] = at(0.999);
  state.counters["complete_max"] = complete.back();
  state.counters["examined"] = static_cast<double>(counts.examined) / 1000.0;
  state.counters["leaves"] = static_cast<double>(counts.leaves) / 1000.0;
}
BENCHMARK(BM_IndexCompletion)
    ->Arg(10000)->Arg(100000)->Arg(static_cast<int64_t>(kWithoutW))
    ->ArgNames({"keyframes"})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

// The daemon's rescore keeps an index over its own map, which grows a keyframe a second
// while an unmerged peer waits; the heartbeat asks every 50 ms whether to rebuild it.
// Second argument: 0 = the rule before IndexRefresh (rebuild whenever the map grew and
// 0.2 s passed), 1 = IndexRefresh's default. Simulated time, real builds of the real
// index (thread CPU): rescore_core_share is the share of one core the rebuilds took.
void BM_RescoreRefresh(benchmark::State& state) {
  const size_t n = static_cast<size_t>(state.range(0));
  constexpr double kSimulatedS = 30.0, kTickS = 0.05, kKeyframesPerS = 1.0, kOldPeriodS = 0.2;
  const auto& all = robots(n + static_cast<size_t>(kSimulatedS * kKeyframesPerS) + 1).own.keyframes;
  std::vector<KeyframeDescriptor> qs(all.size());  // q only: the copy per build is not timed
  for (size_t i = 0; i < all.size(); ++i) qs[i].d.q = all[i].d.q;
  size_t builds = 0;
  double build_s = 0;
  for (auto _ : state) {
    IndexRefresh refresh;
    double last_old = -1e9;
    size_t built_old = 0;
    builds = 0, build_s = 0;
    for (double t = 0; t < kSimulatedS; t += kTickS) {
      const size_t own = n + static_cast<size_t>(t * kKeyframesPerS);
      const bool due = state.range(1) == 0 ? own != built_old && t - last_old >= kOldPeriodS : refresh.due(t, own);
      if (!due) continue;
      const std::vector<KeyframeDescriptor> map(qs.begin(), qs.begin() + static_cast<std::ptrdiff_t>(own));
      const double c0 = thread_cpu_ms();
      benchmark::DoNotOptimize(PlaceIndex(map));
      const double s = (thread_cpu_ms() - c0) * 1e-3;
      refresh.built(t, own, s);
      last_old = t, built_old = own;
      ++builds, build_s += s;
    }
  }
  state.counters["keyframes"] = static_cast<double>(n);
  state.counters["rescore_builds"] = static_cast<double>(builds);
  state.counters["rescore_build_s"] = build_s;
  state.counters["rescore_core_share"] = build_s / kSimulatedS;
}
BENCHMARK(BM_RescoreRefresh)
    ->ArgsProduct({{10000, 100000}, {0, 1}})
    ->ArgNames({"keyframes", "policy"})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

// merge_total for two robots of N keyframes each (every peer q is queried).
void BM_MergeScale(benchmark::State& state) {
  const size_t n = static_cast<size_t>(state.range(0));
  const Robots& r = robots(n);
  const auto backend = make_descriptor_backend({});
  const MergeConfig config;
  double merge = 0, query = 0;
  for (auto _ : state) {
    const MergeOutcome m = merge_robot_maps(r.own, r.peer, *backend, config);
    merge += m.timing.total_ms;
    query += m.timing.query_ms;
  }
  const double it = static_cast<double>(state.iterations());
  state.counters["keyframes"] = static_cast<double>(n);
  state.counters["merge_total_ms"] = merge / it;
  state.counters["query_ms"] = query / it;
  state.counters["merge_us_a_keyframe"] = merge / it * 1e3 / static_cast<double>(n);
  // What the engine holds for the two robots' keyframes (counted, and as the process's
  // resident set grew when they were made), for the growth with N.
  const size_t held = keyframe_bytes(r.own.keyframes) + keyframe_bytes(r.peer.keyframes);
  state.counters["engine_keyframe_bytes"] = static_cast<double>(held);
  state.counters["engine_bytes_a_keyframe"] = static_cast<double>(held) / static_cast<double>(2 * n);
  state.counters["robots_rss_mb"] = r.resident_mb;
}
BENCHMARK(BM_MergeScale)->Arg(1000)->Arg(10000)->Arg(100000)->Iterations(1)->Unit(benchmark::kMillisecond);

}  // namespace

FRAME_BENCHMARK_MAIN()
