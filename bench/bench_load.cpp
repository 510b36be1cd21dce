// Loading a robot's map: the balm split of `frame merge` (A = scans 0-114, B = 115-176).
// BM_Insert*: the voxel-map insertion alone, on scans already in memory and in the map frame:
//   Legacy = the node-based std::unordered_map index it replaced (kept here as the baseline),
//   VoxelMap = core/submap/voxel's open-addressing index, grown from empty, and Reserved =
//   sized first (VoxelMap::reserve).
// BM_BuildBalmSplit: build_robot_map for both robots from disk (read, descriptors, insert),
//   with the counters load_ms / descriptors_ms / insert_ms it reports; argument = threads.
// BM_Describe*: the descriptor of every balm scan, on one thread, on scans already in memory
//   (sensor frame): ProjectBand = the band range image alone, Descriptor = the whole
//   fourier backend (range image, floor and ceiling, profiles, rings, D2 outline).
// BM_ParseKittiBalm: the KITTI .bin parser, on every balm file already in memory (with the copy
//   into the loader's buffer that read() makes).
#include "bench/bench_main.hpp"
#include "core/io/sequence.hpp"
#include "core/io/point_file.hpp"
#include "core/pipeline/offline.hpp"
#include "core/scan/range_image.hpp"
#include "core/submap/voxel.hpp"

#include <benchmark/benchmark.h>

#include <filesystem>
#include <unordered_map>

namespace {

using namespace frame;

std::string balm_dir() { return std::string(FRAME_DATA_DIR) + "/balm"; }

// The index VoxelMap had before: one unordered_map node a voxel, pointing into its chunk.
class LegacyVoxelMap {
 public:
  explicit LegacyVoxelMap(double voxel_m) : inv_voxel_(static_cast<float>(1.0 / voxel_m)) {}
  void insert(const Cloud& points_map) {
    constexpr float inv_chunk = 1.0f / 4.0f;
    for (const auto& p : points_map) {
      if (!p.allFinite()) continue;
      auto [it, inserted] = voxels_.try_emplace(voxel_key(p, inv_voxel_), Slot{nullptr, 0});
      if (inserted) {
        Chunk& chunk = chunks_[voxel_key(p, inv_chunk)];
        it->second = {&chunk, static_cast<uint32_t>(chunk.cells.size())};
        chunk.cells.push_back({Eigen::Vector3f::Zero(), 0, it->first});
      }
      Cell& c = it->second.chunk->cells[it->second.index];
      c.sum += p;
      ++c.n;
    }
  }
  size_t size() const { return voxels_.size(); }

 private:
  struct Cell { Eigen::Vector3f sum; uint32_t n; uint64_t key; };
  struct Chunk { std::vector<Cell> cells; };
  struct Slot { Chunk* chunk; uint32_t index; };
  float inv_voxel_;
  std::unordered_map<uint64_t, Slot> voxels_;
  std::unordered_map<uint64_t, Chunk> chunks_;
};

// Every balm scan, in the map frame.
const std::vector<Cloud>* scans_in_map() {
  static const std::unique_ptr<std::vector<Cloud>> scans = []() -> std::unique_ptr<std::vector<Cloud>> {
    if (!std::filesystem::exists(balm_dir() + "/poses.txt")) return nullptr;
    const Sequence seq = open_sequence(balm_dir());
    auto out = std::make_unique<std::vector<Cloud>>();
    for (size_t k = 0; k < seq.size(); ++k) {
      Cloud c = load_scan(seq, k);
      for (auto& p : c) p = (seq.poses[k] * p.cast<double>()).cast<float>();
      out->push_back(std::move(c));
    }
    return out;
  }();
  return scans.get();
}

template <class Map>
void insert_all(benchmark::State& state, size_t reserve = 0) {
  const auto* scans = scans_in_map();
  if (!scans) {
    state.SkipWithError("../shared/data/balm not found: skipping");
    return;
  }
  size_t points = 0, voxels = 0;
  for (auto _ : state) {
    Map m(0.1);
    if constexpr (std::is_same_v<Map, VoxelMap>) m.reserve(reserve);
    points = 0;
    for (const Cloud& c : *scans) m.insert(c), points += c.size();
    voxels = m.size();
    benchmark::DoNotOptimize(voxels);
  }
  state.counters["points"] = static_cast<double>(points);
  state.counters["voxels"] = static_cast<double>(voxels);
  state.counters["ns_a_point"] = benchmark::Counter(static_cast<double>(points), benchmark::Counter::kIsIterationInvariantRate |
                                                                                    benchmark::Counter::kInvert);
}
void BM_InsertLegacy(benchmark::State& state) { insert_all<LegacyVoxelMap>(state); }
void BM_InsertVoxelMap(benchmark::State& state) { insert_all<VoxelMap>(state); }
BENCHMARK(BM_InsertLegacy)->Unit(benchmark::kMillisecond)->MinTime(2.0);
// The same into an index sized first for the 655k voxels of the whole of balm, as the loaders
// size a robot's (core/pipeline/offline.cpp).
void BM_InsertVoxelMapReserved(benchmark::State& state) { insert_all<VoxelMap>(state, 655461); }
BENCHMARK(BM_InsertVoxelMap)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_InsertVoxelMapReserved)->Unit(benchmark::kMillisecond)->MinTime(2.0);

// Every balm scan in its sensor frame, with its pose.
struct SensorScans {
  std::vector<Cloud> scans;
  std::vector<Pose> poses;
  std::vector<std::string> files;  // the raw bytes of every scan file
};
const SensorScans* scans_in_sensor() {
  static const std::unique_ptr<SensorScans> scans = []() -> std::unique_ptr<SensorScans> {
    if (!std::filesystem::exists(balm_dir() + "/poses.txt")) return nullptr;
    const Sequence seq = open_sequence(balm_dir());
    auto out = std::make_unique<SensorScans>();
    for (size_t k = 0; k < seq.size(); ++k) {
      out->scans.push_back(load_scan(seq, k));
      out->files.push_back(read_file_bounded(seq.scans[k], kMaxCloudFileBytes));
    }
    out->poses = seq.poses;
    return out;
  }();
  return scans.get();
}

template <class F>
void describe_all(benchmark::State& state, F&& f) {
  const SensorScans* s = scans_in_sensor();
  if (!s) {
    state.SkipWithError("../shared/data/balm not found: skipping");
    return;
  }
  size_t points = 0;
  for (auto _ : state) {
    points = 0;
    for (size_t k = 0; k < s->scans.size(); ++k) f(s->scans[k], s->poses[k]), points += s->scans[k].size();
  }
  state.counters["scans"] = static_cast<double>(s->scans.size());
  state.counters["ns_a_point"] = benchmark::Counter(static_cast<double>(points), benchmark::Counter::kIsIterationInvariantRate |
                                                                                    benchmark::Counter::kInvert);
}
void BM_DescribeProjectBand(benchmark::State& state) {
  const RangeImageConfig config;
  describe_all(state, [&](const Cloud& scan, const Pose& T) {
    benchmark::DoNotOptimize(project_band(scan, leveling_rotation(T), config));
  });
}
BENCHMARK(BM_DescribeProjectBand)->Unit(benchmark::kMillisecond)->MinTime(2.0);
void BM_DescribeDescriptor(benchmark::State& state) {
  const auto backend = make_descriptor_backend({});
  describe_all(state, [&](const Cloud& scan, const Pose& T) { benchmark::DoNotOptimize(backend->compute(scan, T, {})); });
}
BENCHMARK(BM_DescribeDescriptor)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_ParseKittiBalm(benchmark::State& state) {
  const SensorScans* s = scans_in_sensor();
  if (!s) {
    state.SkipWithError("../shared/data/balm not found: skipping");
    return;
  }
  // Each file copied into one reused buffer first, as the loader's read() leaves it: the
  // parser reads bytes in cache, not the whole data set from memory.
  std::vector<char> buffer;
  for (auto _ : state)
    for (const std::string& f : s->files) {
      buffer.assign(f.begin(), f.end());
      benchmark::DoNotOptimize(parse_kitti_bin(std::string_view(buffer.data(), buffer.size()), "scan"));
    }
  size_t bytes = 0;
  for (const std::string& f : s->files) bytes += f.size();
  state.counters["points"] = static_cast<double>(bytes / 16);
}
BENCHMARK(BM_ParseKittiBalm)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_BuildBalmSplit(benchmark::State& state) {
  if (!std::filesystem::exists(balm_dir() + "/poses.txt")) {
    state.SkipWithError("../shared/data/balm not found: skipping");
    return;
  }
  const Sequence seq = open_sequence(balm_dir());
  const auto backend = make_descriptor_backend({});
  BuildOptions a, b;
  a.last = 115, b.first = 115;
  a.threads = b.threads = static_cast<int>(state.range(0));
  double load = 0, desc = 0, insert = 0;
  for (auto _ : state) {
    BuildStats sa, sb;
    const RobotMap ra = build_robot_map(seq, *backend, a, &sa);
    const RobotMap rb = build_robot_map(seq, *backend, b, &sb);
    benchmark::DoNotOptimize(ra.map.size() + rb.map.size());
    load += sa.load_ms + sb.load_ms;
    desc += sa.descriptors_ms + sb.descriptors_ms;
    insert += sa.insert_ms + sb.insert_ms;
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["threads"] = threads_or_default(a.threads);
  state.counters["load_ms"] = load / n;
  state.counters["descriptors_ms"] = desc / n;
  state.counters["insert_ms"] = insert / n;
}
BENCHMARK(BM_BuildBalmSplit)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace

FRAME_BENCHMARK_MAIN()
