// The distribution of the distances between every two points of a 2D point set, counted in
// bins given by their squared edges: the D2 shape distribution of the fourier backend's wall
// outline (core/descriptor/fourier.cpp). An outline has a few hundred points, so a scan's
// descriptor counts some 100 000 pairs: this is the part of describing that grows with the
// square of the outline.
#pragma once

#include "core/common/types.hpp"

#include <array>
#include <cstdint>
#include <vector>

namespace frame {

constexpr int kPairDistanceBins = 16;

// counts[b] = the pairs {i < j} with edges2[b] <= |p_i - p_j|^2 < edges2[b + 1]; pairs outside
// [edges2.front(), edges2.back()) are not counted. edges2 must be ascending. The counts are
// exact, so they do not depend on the order the pairs are visited in.
std::array<uint64_t, kPairDistanceBins> pair_distance_histogram(const std::vector<Eigen::Vector2f>& points,
                                                                const std::array<float, kPairDistanceBins + 1>& edges2);

}  // namespace frame
