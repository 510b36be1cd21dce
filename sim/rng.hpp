// Deterministic randomness for the simulator.
// Sequential choices (world layout, paths) use std::mt19937_64, whose output the standard
// fixes; uniform and Gaussian draws are computed here rather than with std distributions,
// whose output differs between standard libraries. Per-ray noise uses a counter-based hash
// so that the output does not depend on how OpenMP splits the rays.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace frame::sim {

inline uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

inline uint64_t hash_combine(uint64_t a, uint64_t b) { return splitmix64(a ^ splitmix64(b + 0x632BE59BD9B4E019ull)); }
inline uint64_t hash3(uint64_t a, uint64_t b, uint64_t c) { return hash_combine(hash_combine(a, b), c); }

// [0, 1) from the top 53 bits.
inline double unit_from_hash(uint64_t h) { return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0); }

// Standard normal from two hashes (Box-Muller); portable across standard libraries.
inline double gaussian_from_hash(uint64_t h) {
  const double u1 = 1.0 - unit_from_hash(h);  // (0, 1]
  const double u2 = unit_from_hash(splitmix64(h));
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

// Sequential generator: mt19937_64 plus portable conversions.
struct Rng {
  std::mt19937_64 engine;
  explicit Rng(uint64_t seed) : engine(seed) {}
  double uniform() { return unit_from_hash(engine()); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Integer in [0, n).
  int index(int n) { return n <= 0 ? 0 : static_cast<int>(engine() % static_cast<uint64_t>(n)); }
  bool chance(double p) { return uniform() < p; }
  double gaussian() { return gaussian_from_hash(engine()); }
};

}  // namespace frame::sim
